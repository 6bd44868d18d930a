"""Drawing a :class:`~dessin.view.drawables.Drawing` with OpenGL (moderngl).

One :class:`Renderer` per GL context draws into any framebuffer: the glfw
window's screen or an offscreen one. :func:`headless` makes the context
without a display (EGL, Mesa's llvmpipe on a machine without a GPU) and
:meth:`Renderer.image` returns the picture as an ``(H, W, 3)`` uint8 array,
top row first.

Styles:

- ``shaded``: a key light from the viewer's upper left, a fill, a sky/ground
  ambient and a rim, on a soft gradient; a flat shadow of the figure on the
  floor (MIN blending, so overlapping limbs do not darken it twice). Draw
  order: the grid and floor patches; the ghost (input pose) as one blended
  layer (its front-most surface: a depth pre-pass, then an equal-depth pass)
  and the depth reset, so the solid suggestion lies wholly over it; the solid
  figure and its loads; the furniture as one blended layer against the
  figure's depth (in front of the figure it tints it, behind it it is
  hidden), with its edges drawn as lines; the force arrows and the
  centre-of-mass sign last, through the figure, then the targets' marks.
  The support polygon and the centre of mass's floor mark fade as the camera
  comes down to the floor (seen edge on they would read as a slab).
- ``outline``: line art, black and grey on white: the figure and the ghost
  are each drawn into a normal/depth/part-number buffer, and a screen pass
  marks pixels whose neighbours belong to another part, lie at another depth
  or turn sharply: the figure's silhouette and creases in black; the ghost's
  dashed grey, only outside the solid figure (so what is traced inside it is
  the suggestion alone). The furniture's edges are thin grey lines, hidden
  behind the figure and behind the furniture's own faces, seen through in
  front of the figure. No fills, no colour: the force arrows and the centre
  of mass are traced like the figure, in dark grey, through it (outlined
  shafts and heads; the centre of mass an open circle with a cross, the
  drafting mark); the support polygon's outline and the targets' marks in
  grey (their colours' luma, darkened); the grid only when asked for.
"""

from __future__ import annotations

import numpy as np

from dessin.view.camera import Camera
from dessin.view.drawables import TARGET_RGBA, Drawing, Layer

STYLES = ("shaded", "outline")
# Antialiasing: llvmpipe's multisampling costs ~10x the whole frame, so the
# shaded picture is drawn once and smoothed by a post pass (FXAA-style, edges
# found by luma contrast, blended along them); SAMPLES > 0 uses MSAA instead.
SAMPLES = 0
SHADOW_RGBA = (0.70, 0.72, 0.76, 1.0)  # the floor shadow's colour (MIN-blended)
# The furniture's faces are pushed back in depth by a slope-scaled offset (glPolygonOffset: factor,
# units), so that its edges, drawn on those faces, win over them at every angle: a constant bias
# lost to faces seen at a grazing angle, and a wall's edge broke into dashes and kinks.
PROP_FACE_OFFSET = (1.0, 2.0)
FLAT_ELEVATION = 0.5  # sin of the camera's elevation from which the floor patches show at full strength
MARK_LINE_PX = 2.0  # the targets' lines: as heavy as the traced outlines
MARK_INK = (0.25, 0.25, 0.25)  # line art: the force arrows' and the centre of mass's outlines

_MESH_VS = """
#version 330
uniform mat4 mvp;
uniform mat4 view;
uniform vec3 shadow_dir;   // light direction (towards the light), world
uniform float shadow_z;    // floor height; shadow_dir.z > 0 projects onto it
uniform int shadow;
in vec3 in_pos;
in vec3 in_nrm;
in vec4 in_col;
in float in_id;
out vec3 v_nrm;
out vec3 v_wnrm;
out vec3 v_view;
out vec4 v_col;
flat out float v_id;
void main() {
    vec3 p = in_pos;
    if (shadow == 1) {
        p = p - shadow_dir * ((p.z - shadow_z) / shadow_dir.z);
        p.z = shadow_z + 0.001;
    }
    gl_Position = mvp * vec4(p, 1.0);
    v_view = (view * vec4(p, 1.0)).xyz;
    v_nrm = mat3(view) * in_nrm;
    v_wnrm = in_nrm;
    v_col = in_col;
    v_id = in_id;
}
"""

_SHADED_FS = """
#version 330
uniform vec3 key;     // view space, towards the light
uniform vec3 fill;
uniform int flat_color;   // 0 lit, 1 vertex colour, 2 flat_rgba, 3 vertex colour as grey ink
uniform vec4 flat_rgba;
uniform float alpha_scale;  // flat_color 1 and 3: the vertex colour's opacity times this (the floor marks' fade)
const float INK_GREY = 0.6;  // flat_color 3: grey = this * the colour's luma
in vec3 v_nrm;
in vec3 v_wnrm;
in vec3 v_view;
in vec4 v_col;
flat in float v_id;
out vec4 f_color;
void main() {
    if (flat_color == 1) { f_color = vec4(v_col.rgb, v_col.a * alpha_scale); return; }
    if (flat_color == 2) { f_color = flat_rgba; return; }
    if (flat_color == 3) { f_color = vec4(vec3(INK_GREY * dot(v_col.rgb, vec3(0.299, 0.587, 0.114))), v_col.a * alpha_scale); return; }
    vec3 n = normalize(v_nrm);
    vec3 wn = normalize(v_wnrm);
    if (!gl_FrontFacing) { n = -n; wn = -wn; }
    vec3 v = normalize(-v_view);
    float k = max(dot(n, key), 0.0);
    float f = max(dot(n, fill), 0.0);
    vec3 sky = vec3(0.52, 0.55, 0.60);
    vec3 ground = vec3(0.26, 0.24, 0.23);
    vec3 ambient = mix(ground, sky, 0.5 + 0.5 * wn.z);
    float spec = pow(max(dot(reflect(-key, n), v), 0.0), 28.0) * 0.12;
    float rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * 0.18;
    vec3 c = v_col.rgb * (ambient + 0.72 * k + 0.22 * f) + spec + rim * vec3(0.9, 0.95, 1.0);
    f_color = vec4(pow(c, vec3(0.95)), v_col.a);
}
"""

_GBUFFER_FS = """
#version 330
in vec3 v_nrm;
in vec3 v_wnrm;
in vec3 v_view;
in vec4 v_col;
flat in float v_id;
out vec4 g;   // view normal x, y (z >= 0 follows), linear depth, part number
void main() {
    vec3 n = normalize(v_nrm);
    if (!gl_FrontFacing) n = -n;
    g = vec4(n.xy, -v_view.z, v_id);
}
"""

_QUAD_VS = """
#version 330
in vec2 in_xy;
out vec2 uv;
void main() { uv = 0.5 * in_xy + 0.5; gl_Position = vec4(in_xy, 0.0, 1.0); }
"""

_BACKGROUND_FS = """
#version 330
in vec2 uv;
out vec4 f_color;
void main() {
    vec3 top = vec3(0.80, 0.84, 0.89);
    vec3 bottom = vec3(0.97, 0.97, 0.96);
    f_color = vec4(mix(bottom, top, smoothstep(0.0, 1.0, uv.y)), 1.0);
}
"""

_EDGE_FS = """
#version 330
uniform sampler2D g;
uniform sampler2D cover;   // the solid figure's buffer
uniform int use_cover;     // 1: no lines inside the solid figure (the ghost)
uniform int dashed;        // 1: dashes along the line
uniform vec3 ink;
uniform float crease;   // cos of the angle between neighbouring normals that counts as an edge
in vec2 uv;
out vec4 f_color;
vec3 normal_of(vec4 s) { return vec3(s.xy, sqrt(max(0.0, 1.0 - dot(s.xy, s.xy)))); }
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    if (use_cover == 1 && texelFetch(cover, p, 0).w != 0.0) discard;
    vec4 c = texelFetch(g, p, 0);
    vec3 cn = normal_of(c);
    float across_x = 0.0, across_y = 0.0;   // edge found towards the x / the y neighbours
    for (int i = 0; i < 4; i++) {
        ivec2 o = (i == 0) ? ivec2(1, 0) : (i == 1) ? ivec2(-1, 0) : (i == 2) ? ivec2(0, 1) : ivec2(0, -1);
        vec4 q = texelFetch(g, p + o, 0);
        float e = 0.0;
        if (q.w != c.w) {
            // silhouettes, and part boundaries on the nearer side only (one line, not two)
            if (c.w == 0.0 || q.w == 0.0 || c.z <= q.z + 1e-4) e = 0.5;
        } else if (c.w != 0.0) {
            if (abs(q.z - c.z) > 0.04 * c.z) e = 0.5;
            else if (dot(normal_of(q), cn) < crease) e = 0.35;
        }
        if (i < 2) across_x += e; else across_y += e;
    }
    float e = min(across_x + across_y, 1.0);
    // A line found across x runs along y: dash it by y (and the other way), so any direction is dashed.
    if (dashed == 1 && e > 0.0 && ((across_x >= across_y ? p.y : p.x) / 5) % 2 == 1) discard;
    f_color = vec4(ink, e);
}
"""

_FAR_VS = """
#version 330
in vec2 in_xy;
void main() { gl_Position = vec4(in_xy, 1.0, 1.0); }
"""

_FAR_FS = """
#version 330
out vec4 f_color;
void main() { f_color = vec4(0.0); }
"""

_FXAA_FS = """
#version 330
uniform sampler2D image;
uniform vec2 texel;
uniform int smooth_edges;   // 0: plain (scaled) copy
in vec2 uv;
out vec4 f_color;
float luma(vec3 c) { return dot(c, vec3(0.299, 0.587, 0.114)); }
void main() {
    if (smooth_edges == 0) { f_color = vec4(texture(image, uv).rgb, 1.0); return; }
    // Unfiltered fetches for the contrast test: most pixels stop here.
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 m = texelFetch(image, p, 0).rgb;
    float lm = luma(m);
    float lnw = luma(texelFetch(image, p + ivec2(-1, -1), 0).rgb);
    float lne = luma(texelFetch(image, p + ivec2(1, -1), 0).rgb);
    float lsw = luma(texelFetch(image, p + ivec2(-1, 1), 0).rgb);
    float lse = luma(texelFetch(image, p + ivec2(1, 1), 0).rgb);
    float lo = min(lm, min(min(lnw, lne), min(lsw, lse)));
    float hi = max(lm, max(max(lnw, lne), max(lsw, lse)));
    if (hi - lo < max(0.04, hi * 0.12)) { f_color = vec4(m, 1.0); return; }
    vec2 dir = vec2(-((lnw + lne) - (lsw + lse)), (lnw + lsw) - (lne + lse));
    float reduce = max((lnw + lne + lsw + lse) * 0.03125, 1.0 / 128.0);
    float scale = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * scale, vec2(-8.0), vec2(8.0)) * texel;
    vec3 a = 0.5 * (texture(image, uv + dir * (1.0 / 3.0 - 0.5)).rgb + texture(image, uv + dir * (2.0 / 3.0 - 0.5)).rgb);
    vec3 b = a * 0.5 + 0.25 * (texture(image, uv - dir * 0.5).rgb + texture(image, uv + dir * 0.5).rgb);
    float lb = luma(b);
    f_color = vec4((lb < lo || lb > hi) ? a : b, 1.0);
}
"""

_STRIDE = 11  # floats per vertex: position 3, normal 3, colour 4, part number 1


def _interleave(layer: Layer) -> bytes:
    data = np.empty((len(layer.positions), _STRIDE), dtype="f4")
    data[:, 0:3] = layer.positions
    data[:, 3:6] = layer.normals
    data[:, 6:10] = layer.colors
    data[:, 10] = layer.ids
    return data.tobytes()


class _GpuMesh:
    """A vertex/index buffer pair reused across frames (reallocated only when it grows)."""

    def __init__(self, ctx, programs):
        self.ctx, self.programs = ctx, programs
        self.vbo = self.ibo = None
        self.vaos = {}
        self.count = 0

    def upload(self, layer: Layer, mode: str = "triangles") -> None:
        vdata = _interleave(layer)
        idata = np.asarray(layer.indices, dtype="u4").tobytes() if mode == "triangles" else None
        if not vdata:
            self.count = 0
            return
        if self.vbo is None or self.vbo.size < len(vdata) or (idata and self.ibo.size < len(idata)):
            for vao in self.vaos.values():
                vao.release()
            for b in (self.vbo, self.ibo):
                if b is not None:
                    b.release()
            self.vbo = self.ctx.buffer(reserve=max(len(vdata), 64) * 2)
            self.ibo = self.ctx.buffer(reserve=max(len(idata or b""), 64) * 2)
            self.vaos = {}
            for name, prog in self.programs.items():
                fmt = [(self.vbo, "3f 3f 4f 1f", "in_pos", "in_nrm", "in_col", "in_id")]
                self.vaos[name] = self.ctx.vertex_array(prog, fmt, index_buffer=self.ibo if mode == "triangles" else None, skip_errors=True)
        self.vbo.write(vdata)
        if idata:
            self.ibo.write(idata)
            self.count = len(layer.indices) * 3
        else:
            self.count = len(layer.positions)

    def draw(self, program: str, mode) -> None:
        if self.count:
            self.vaos[program].render(mode, vertices=self.count)


class Renderer:
    """Draws scenes in one moderngl context."""

    def __init__(self, ctx):
        import moderngl

        self.mgl = moderngl
        self.ctx = ctx
        self.shaded = ctx.program(vertex_shader=_MESH_VS, fragment_shader=_SHADED_FS)
        self.gbuffer = ctx.program(vertex_shader=_MESH_VS, fragment_shader=_GBUFFER_FS)
        self.background = ctx.program(vertex_shader=_QUAD_VS, fragment_shader=_BACKGROUND_FS)
        self.edges = ctx.program(vertex_shader=_QUAD_VS, fragment_shader=_EDGE_FS)
        quad = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], dtype="f4").tobytes())
        self.bg_vao = ctx.vertex_array(self.background, [(quad, "2f", "in_xy")])
        self.edge_vao = ctx.vertex_array(self.edges, [(quad, "2f", "in_xy")])
        self.fxaa = ctx.program(vertex_shader=_QUAD_VS, fragment_shader=_FXAA_FS)
        self.fxaa_vao = ctx.vertex_array(self.fxaa, [(quad, "2f", "in_xy")])
        self.far = ctx.program(vertex_shader=_FAR_VS, fragment_shader=_FAR_FS)
        self.far_vao = ctx.vertex_array(self.far, [(quad, "2f", "in_xy")])
        programs = {"shaded": self.shaded, "gbuffer": self.gbuffer}
        self.meshes = {k: _GpuMesh(ctx, programs) for k in ("solid", "ghost", "props", "prop_lines", "overlay", "lines", "grid", "marks", "targets", "cross")}
        self._targets = {}

    # ------------------------------------------------------------ buffers

    def _upload(self, scene: Drawing) -> None:
        self.meshes["solid"].upload(scene.solid)
        self.meshes["ghost"].upload(scene.ghost if scene.ghost is not None else Layer.empty())
        self.meshes["props"].upload(scene.props)
        self.meshes["overlay"].upload(scene.overlay)
        self.meshes["marks"].upload(scene.marks)
        lines = _segments(scene.lines, scene.line_colors)
        self.meshes["grid"].upload(_segments(scene.grid, scene.grid_colors), mode="lines")
        self.meshes["lines"].upload(lines, mode="lines")
        self.meshes["prop_lines"].upload(_segments(scene.prop_lines, np.ones((len(scene.prop_lines), 4))), mode="lines")
        self.meshes["targets"].upload(_segments(scene.target_lines, np.tile(TARGET_RGBA, (len(scene.target_lines), 1))), mode="lines")

    def _gbuffer_target(self, size, key):
        t = self._targets.get((key, size))
        if t is None:
            tex = self.ctx.texture(size, 4, dtype="f4")
            tex.filter = (self.mgl.NEAREST, self.mgl.NEAREST)
            tex.repeat_x = tex.repeat_y = False
            t = (self.ctx.framebuffer([tex], self.ctx.depth_renderbuffer(size)), tex)
            self._targets[(key, size)] = t
        return t

    # ------------------------------------------------------------ drawing

    def _uniforms(self, camera: Camera, size, scene: Drawing) -> None:
        aspect = size[0] / size[1]
        view = camera.view()
        mvp = camera.matrix(aspect)
        # Lights ride with the camera (view space: x right, y up, z towards the viewer), so
        # every view is lit from the upper left, the way drawings usually are.
        key = _unit([-0.45, 0.6, 0.65])
        fill = _unit([0.7, -0.1, 0.35])
        for prog in (self.shaded, self.gbuffer):
            prog["mvp"].write(mvp.T.astype("f4").tobytes())
            prog["view"].write(view.T.astype("f4").tobytes())
            if "shadow_dir" in prog:
                prog["shadow_dir"].value = tuple(_unit([0.25, 0.3, 1.0]))
                prog["shadow_z"].value = scene.floor_z
                prog["shadow"].value = 0
        self.shaded["key"].value = tuple(key)
        self.shaded["fill"].value = tuple(fill)
        self.shaded["alpha_scale"].value = 1.0

    def draw(self, scene: Drawing, camera: Camera, fbo, size, style: str = "shaded", grid: bool | None = None) -> None:
        """Draw ``scene`` into framebuffer ``fbo`` of ``size`` (w, h) pixels; the floor grid when
        ``grid`` says so, by default in the shaded style only (line art has none unless asked)."""
        if style not in STYLES:
            raise ValueError(f"unknown style {style!r}")
        ctx, mgl = self.ctx, self.mgl
        self._upload(scene)
        grid = style == "shaded" if grid is None else grid
        self._uniforms(camera, size, scene)
        if style == "shaded":
            self._draw_shaded(fbo, scene, grid, camera)
        else:
            self._draw_outline(fbo, size, scene, camera, grid)
        ctx.disable(mgl.BLEND | mgl.DEPTH_TEST)

    def _draw_shaded(self, fbo, scene: Drawing, grid: bool, camera: Camera) -> None:
        ctx, mgl, m = self.ctx, self.mgl, self.meshes
        fbo.use()
        fbo.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE)
        self.bg_vao.render(mgl.TRIANGLE_STRIP)
        ctx.enable(mgl.BLEND)
        ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        # The figure's shadow on the floor: MIN blending darkens each pixel once.
        self.shaded["flat_color"].value = 2
        self.shaded["flat_rgba"].value = SHADOW_RGBA
        self.shaded["shadow"].value = 1
        ctx.blend_equation = mgl.MIN
        ctx.enable(mgl.CULL_FACE)  # closed meshes: the front faces cover everything
        m["solid"].draw("shaded", mgl.TRIANGLES)
        ctx.disable(mgl.CULL_FACE)
        ctx.blend_equation = mgl.FUNC_ADD
        self.shaded["shadow"].value = 0
        self.shaded["flat_color"].value = 1
        ctx.enable(mgl.DEPTH_TEST)
        ctx.depth_mask = False
        if grid:
            m["grid"].draw("shaded", mgl.LINES)
        self._floor_marks(camera, ("lines", "overlay"))
        ctx.depth_mask = True
        self.shaded["flat_color"].value = 0
        ctx.enable(mgl.CULL_FACE)
        if m["ghost"].count:
            # The ghost lies under the solid figure: drawn first, then the depth is cleared so
            # that the solid figure covers it wholly.
            self._front_surface("ghost")
            self._clear_depth(fbo)
        m["solid"].draw("shaded", mgl.TRIANGLES)
        if m["props"].count:
            # Furniture after the solid figure, against its depth: in front of the figure it
            # tints it, behind the figure it is hidden; its edges make it readable.
            ctx.polygon_offset = PROP_FACE_OFFSET
            self._front_surface("props")
            ctx.polygon_offset = (0.0, 0.0)
            ctx.disable(mgl.CULL_FACE)
            self._prop_lines((0.22, 0.24, 0.28, 0.75))
        ctx.disable(mgl.CULL_FACE)
        self._draw_marks()
        self._draw_through("targets", flat_color=1)

    def _prop_lines(self, rgba) -> None:
        """The furniture's edges, against the depth drawn so far (the furniture's own front faces
        among it, pushed back by PROP_FACE_OFFSET: so its hidden edges stay hidden)."""
        self.shaded["flat_color"].value = 2
        self.shaded["flat_rgba"].value = rgba
        self.ctx.depth_func = "<="
        self.meshes["prop_lines"].draw("shaded", self.mgl.LINES)
        self.ctx.depth_func = "<"
        self.shaded["flat_color"].value = 0

    def _front_surface(self, name: str) -> None:
        """A translucent mesh as one blended layer: its front-most surface (a depth pre-pass that
        keeps the colour, then an equal-depth pass), so where it overlaps itself it is not darker."""
        ctx, mgl = self.ctx, self.mgl
        ctx.blend_func = mgl.ZERO, mgl.ONE
        self.meshes[name].draw("shaded", mgl.TRIANGLES)
        ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        ctx.depth_func = "<="
        self.meshes[name].draw("shaded", mgl.TRIANGLES)
        ctx.depth_func = "<"

    def _clear_depth(self, fbo) -> None:
        # moderngl clears colour and depth together; a full-screen quad at the far plane
        # with the colour masked by blending resets the depth alone.
        ctx, mgl = self.ctx, self.mgl
        ctx.depth_func = "1"
        ctx.blend_func = mgl.ZERO, mgl.ONE
        self.far_vao.render(mgl.TRIANGLE_STRIP)
        ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        ctx.depth_func = "<"

    def _draw_marks(self) -> None:
        # The centre of mass lies inside the body: drawn last, through it.
        ctx, mgl = self.ctx, self.mgl
        ctx.disable(mgl.DEPTH_TEST)
        ctx.enable(mgl.CULL_FACE)
        self.shaded["flat_color"].value = 0
        self.meshes["marks"].draw("shaded", mgl.TRIANGLES)
        ctx.disable(mgl.CULL_FACE)
        ctx.enable(mgl.DEPTH_TEST)

    def _floor_marks(self, camera: Camera, names) -> None:
        """The support polygon (its outline, its patch) and the centre of mass's floor mark, fading
        as the camera comes down to the floor: seen edge on, the polygon's near and far edges and
        its fill under the feet read as a slab (a drum), not as a region of the floor."""
        self.shaded["alpha_scale"].value = float(np.clip(_unit(camera.eye - camera.target)[2] / FLAT_ELEVATION, 0.0, 1.0))
        for name in names:
            self.meshes[name].draw("shaded", self.mgl.LINES if name == "lines" else self.mgl.TRIANGLES)
        self.shaded["alpha_scale"].value = 1.0

    def _draw_through(self, name: str, flat_color: int) -> None:
        """Line meshes drawn over everything (the targets, the centre of mass's cross)."""
        self.ctx.disable(self.mgl.DEPTH_TEST)
        self.shaded["flat_color"].value = flat_color
        self.ctx.line_width = MARK_LINE_PX
        self.meshes[name].draw("shaded", self.mgl.LINES)
        self.ctx.line_width = 1.0
        self.ctx.enable(self.mgl.DEPTH_TEST)

    def _gbuffers(self, size, names) -> dict:
        """Normal/depth/part-number buffers of the named meshes, each on its own (its own depth)."""
        ctx, mgl = self.ctx, self.mgl
        ctx.disable(mgl.BLEND)
        ctx.enable(mgl.DEPTH_TEST | mgl.CULL_FACE)
        out = {}
        for name in names:
            gfbo, tex = self._gbuffer_target(size, name)
            gfbo.use()
            gfbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            self.meshes[name].draw("gbuffer", mgl.TRIANGLES)
            out[name] = tex
        ctx.disable(mgl.CULL_FACE)
        return out

    def _edge_pass(self, fbo, tex, cover, scene, camera_matrix, size, *, ink, crease=0.35, cover_mode=0, dashed=False) -> None:
        """Lines where ``tex``'s parts meet, turn or end; ``cover`` (the solid figure's buffer) hides some."""
        mgl = self.mgl
        fbo.use()
        # Edges only where the scene is: a scissor box around its projected bounds.
        fbo.scissor = _screen_box(scene.scene_bounds, camera_matrix, size)
        tex.use(0)
        cover.use(1)
        e = self.edges
        e["g"].value, e["cover"].value = 0, 1
        e["use_cover"].value = cover_mode
        e["dashed"].value = int(dashed)
        e["ink"].value, e["crease"].value = tuple(ink), crease
        self.edge_vao.render(mgl.TRIANGLE_STRIP)
        fbo.scissor = None

    def _draw_outline(self, fbo, size, scene: Drawing, camera: Camera, grid: bool) -> None:
        ctx, mgl, m = self.ctx, self.mgl, self.meshes
        camera_matrix = camera.matrix(size[0] / size[1])
        g = self._gbuffers(size, [n for n in ("ghost",) if m[n].count] + ["solid"] + [n for n in ("marks",) if m[n].count])
        fbo.use()
        fbo.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        ctx.enable(mgl.DEPTH_TEST)
        # The figure in white fills the depth buffer, so the grid hides behind it.
        self.shaded["flat_color"].value = 2
        self.shaded["flat_rgba"].value = (1.0, 1.0, 1.0, 1.0)
        m["solid"].draw("shaded", mgl.TRIANGLES)
        self.shaded["flat_color"].value = 3  # line art: the grid and the support polygon's outline in grey
        ctx.enable(mgl.BLEND)
        ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        ctx.depth_mask = False
        if grid:
            m["grid"].draw("shaded", mgl.LINES)
        self._floor_marks(camera, ("lines",))  # (no fills: the overlay's patches are left out)
        ctx.depth_mask = True
        if m["props"].count:
            # The furniture's edges in thin grey: hidden behind the figure and behind the
            # furniture's own faces (their depth, no colour), seen through in front of the figure.
            ctx.enable(mgl.CULL_FACE)
            ctx.blend_func = mgl.ZERO, mgl.ONE
            ctx.polygon_offset = PROP_FACE_OFFSET
            m["props"].draw("shaded", mgl.TRIANGLES)
            ctx.polygon_offset = (0.0, 0.0)
            ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
            ctx.disable(mgl.CULL_FACE)
            self._prop_lines((0.35, 0.35, 0.35, 1.0))
        ctx.disable(mgl.DEPTH_TEST)
        if "ghost" in g:  # dashed grey, only outside the solid figure: what is traced inside it is the suggestion
            self._edge_pass(fbo, g["ghost"], g["solid"], scene, camera_matrix, size, ink=(0.5, 0.5, 0.5), crease=0.5, cover_mode=1, dashed=True)
        self._edge_pass(fbo, g["solid"], g["solid"], scene, camera_matrix, size, ink=(0.0, 0.0, 0.0))
        # Line art draws no fills: the force arrows and the centre of mass are traced like the
        # figure (shafts and heads outlined, the centre of mass an open circle), through it, and the
        # centre of mass gets the drafting mark's cross, across the picture plane.
        if "marks" in g:
            self._edge_pass(fbo, g["marks"], g["marks"], scene, camera_matrix, size, ink=MARK_INK)
        if scene.com_radius > 0:
            self.meshes["cross"].upload(_segments(_cross(scene.com, scene.com_radius, camera), np.tile([*MARK_INK, 1.0], (2, 1))), mode="lines")
            self.shaded["flat_color"].value = 1
            self.meshes["cross"].draw("shaded", mgl.LINES)
        self._draw_through("targets", flat_color=3)

    # ------------------------------------------------------------ offscreen

    def _final_target(self, size, style: str, texture: bool = False):
        """(framebuffer to draw into, framebuffer holding the finished picture)."""
        key = ("final", size, style, texture)
        t = self._targets.get(key)
        if t is None:
            samples = SAMPLES if style == "shaded" and not texture else 0
            if samples:
                fbo = self.ctx.framebuffer([self.ctx.renderbuffer(size, 4, samples=samples)], self.ctx.depth_renderbuffer(size, samples=samples))
            else:
                tex = self.ctx.texture(size, 4)
                tex.repeat_x = tex.repeat_y = False
                fbo = self.ctx.framebuffer([tex], self.ctx.depth_renderbuffer(size))
            done = self.ctx.framebuffer([self.ctx.renderbuffer(size, 4)])
            t = self._targets[key] = (fbo, done)
        return t

    def _finish(self, fbo, out, size, style: str, out_size=None) -> None:
        """Resolve (MSAA) or smooth (FXAA pass) ``fbo`` into ``out``; outlines are copied as drawn.

        With ``out_size`` larger than ``size`` the pass also scales the picture up (the window's
        reduced render resolution)."""
        scaled = out_size is not None and tuple(out_size) != tuple(size)
        if not scaled and (fbo.samples or style != "shaded"):
            self.ctx.copy_framebuffer(out, fbo)
            return
        out.use()
        if scaled:
            out.viewport = (0, 0, out_size[0], out_size[1])
        self.ctx.disable(self.mgl.DEPTH_TEST | self.mgl.BLEND)
        tex = fbo.color_attachments[0]
        tex.filter = (self.mgl.LINEAR, self.mgl.LINEAR)
        tex.use(0)
        self.fxaa["image"].value = 0
        self.fxaa["texel"].value = (1.0 / size[0], 1.0 / size[1])
        self.fxaa["smooth_edges"].value = 0 if scaled else 1
        self.fxaa_vao.render(self.mgl.TRIANGLE_STRIP)
        tex.filter = (self.mgl.NEAREST, self.mgl.NEAREST)

    def present(self, scene: Drawing, camera: Camera, screen, size, style: str = "shaded", scale: float = 1.0, smooth: bool = True) -> None:
        """Draw the finished picture into ``screen`` (a window's framebuffer of ``size``),
        rendering at ``scale`` times its resolution (and scaling up) when below 1;
        ``smooth=False`` skips the edge smoothing pass (a plain copy, much cheaper on llvmpipe)."""
        size = (int(size[0]), int(size[1]))
        inner = (max(16, int(size[0] * scale)), max(16, int(size[1] * scale)))
        fbo, _ = self._final_target(inner, style, texture=True)
        self.draw(scene, camera, fbo, inner, style)
        if not smooth and inner == size:
            self.ctx.copy_framebuffer(screen, fbo)
        else:
            self._finish(fbo, screen, inner, style, out_size=size)

    def image(self, scene: Drawing, camera: Camera, size=(1280, 720), style: str = "shaded", grid: bool | None = None) -> np.ndarray:
        """The picture as ``(H, W, 3)`` uint8, top row first (``grid``: as :meth:`draw`)."""
        size = (int(size[0]), int(size[1]))
        fbo, done = self._final_target(size, style)
        self.draw(scene, camera, fbo, size, style, grid)
        self._finish(fbo, done, size, style)
        raw = done.read(components=3, alignment=1)
        return np.frombuffer(raw, dtype=np.uint8).reshape(size[1], size[0], 3)[::-1]


def _segments(segments: np.ndarray, colors: np.ndarray) -> Layer:
    """Line segments ``(L, 2, 3)`` with a colour each as a layer of vertex pairs."""
    n = len(segments)
    return Layer(segments.reshape(-1, 3), np.tile([0.0, 0.0, 1.0], (2 * n, 1)), np.repeat(colors, 2, axis=0), np.zeros(2 * n), np.zeros((0, 3), dtype=np.int64))


def _screen_box(bounds: np.ndarray, matrix: np.ndarray, size, margin: int = 4):
    """Pixel rectangle (x, y, w, h) covering the projection of a world box (whole frame if behind)."""
    lo, hi = bounds
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    h = corners @ matrix.T
    if np.any(h[:, 3] <= 1e-6):
        return (0, 0, size[0], size[1])
    ndc = h[:, :2] / h[:, 3:4]
    px = (ndc + 1.0) / 2.0 * np.asarray(size, dtype=float)
    x0, y0 = np.clip(np.floor(px.min(0)) - margin, 0, None).astype(int)
    x1, y1 = np.minimum(np.ceil(px.max(0)) + margin, size).astype(int)
    return (int(x0), int(y0), max(1, int(x1 - x0)), max(1, int(y1 - y0)))


def _cross(centre, radius: float, camera: Camera) -> np.ndarray:
    """The two strokes ``(2, 2, 3)`` of a cross at ``centre`` in the picture plane of ``camera``."""
    right, up = camera.view()[:2, :3] * radius
    return np.array([[centre - right, centre + right], [centre - up, centre + up]])


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def headless():
    """A standalone moderngl context through EGL (no display needed)."""
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl")
    except Exception as e:  # noqa: BLE001 - the message is for the user, the cause is the driver's
        from dessin.errors import UserError

        raise UserError(f"cannot create a headless OpenGL context through EGL ({e}); install Mesa's EGL (libegl1 libegl-mesa0 libgl1-mesa-dri, scripts/setup-system)") from None
