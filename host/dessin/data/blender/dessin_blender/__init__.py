"""dessin live in Blender: the doll drives an armature, suggestions and edits go back.

Runs inside Blender's own Python: it does not import dessin, it talks to
``dessin serve`` over a socket (the live protocol, dessin.live/1: JSON lines
over TCP, docs/blender.md). Written as a zip by ``dessin blender-addon -o
FILE.zip``; Edit > Preferences > Add-ons > Install from Disk.

The armature ``dessin`` has one bone per dessin body, named as the body, its
head at the body's joint centre (metres, Z up, as dessin's BVH export), the
mannequin's mesh skinned to it (one vertex group per body, weight 1). A pose
bone's rotation is dessin's joint rotation seen in the bone's own rest frame:
basis = rest^T L rest (rest: the bone's rest orientation in the armature;
L: the joint's rotation in its parent body's frame, which in dessin's zero
pose, the rest pose, is parallel to the world).
"""

bl_info = {
    "name": "dessin",
    "author": "dessin",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "3D View > Sidebar > dessin",
    "description": "The dessin drawing doll live: its pose on an armature, suggestions, keyframes, send back",
    "category": "Animation",
}

import json
import socket
import time

import bpy
from mathutils import Quaternion, Vector

ARMATURE = "dessin"
SUGGESTION = "dessin suggestion"
SYNC_PERIOD_S = 1 / 60  # the timer's period while connected: 60 Hz (a cheap ask while the doll is still)
TIMEOUT_S = 5.0  # a reply later than this is a lost server
SUGGEST_TIMEOUT_S = 60.0  # a cold solve takes well under a second; a loaded machine, more
COLORS = {ARMATURE: (0.85, 0.72, 0.58, 1.0), SUGGESTION: (0.45, 0.62, 0.85, 1.0)}


class LinkError(Exception):
    pass


class Connection:
    """One TCP connection to dessin serve: a request, its reply."""

    def __init__(self, address, token=""):
        host, _, port = address.rpartition(":")
        host = host.strip("[]")
        if not host or not port.isdigit():
            raise LinkError(f"address {address!r}: expected HOST:PORT, e.g. 127.0.0.1:7007")
        try:
            self.sock = socket.create_connection((host, int(port)), timeout=TIMEOUT_S)
        except OSError as e:
            raise LinkError(f"{address}: cannot connect ({e.strerror or e}); is `dessin serve` running?") from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.file = self.sock.makefile("rb")
        self.address = address
        self.request("hello", token=token)

    def request(self, op, timeout=TIMEOUT_S, **fields):
        try:
            self.sock.settimeout(timeout)
            self.sock.sendall((json.dumps({"op": op, **fields}) + "\n").encode())
            line = self.file.readline()
        except OSError as e:
            raise LinkError(f"{self.address}: connection lost ({e.strerror or e})") from None
        if not line:
            raise LinkError(f"{self.address}: the server closed the connection")
        reply = json.loads(line)
        if not reply.get("ok"):
            raise LinkError(f"{op}: {reply.get('error')}")
        return reply

    def close(self):
        self.file.close()
        self.sock.close()


_link = {"conn": None, "seq": None, "model": None, "due": 0.0}


# --- the figure: armature + skinned mannequin ---------------------------------------------

def _material(name, color):
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = color  # what the viewport and Workbench draw
    return mat


def _object_mode(context):
    if context.object is not None and context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")


def build_figure(context, name, model):
    """The armature ``name`` (and its mesh ``name + ' mesh'``) from the server's model message."""
    old = bpy.data.objects.get(name)
    if old is not None and old.type == "ARMATURE":
        return old
    _object_mode(context)
    arm = bpy.data.objects.new(name, bpy.data.armatures.new(name))
    context.scene.collection.objects.link(arm)
    context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    bones = {}
    for b in model["bodies"]:
        eb = arm.data.edit_bones.new(b["name"])
        eb.head, eb.tail = Vector(b["head"]), Vector(b["tail"])
        if (eb.tail - eb.head).length < 1e-4:
            eb.tail = eb.head + Vector((0.0, 0.0, 0.05))
        eb.roll = 0.0
        bones[b["name"]] = eb
    for b in model["bodies"]:
        if b["parent"]:
            bones[b["name"]].parent = bones[b["parent"]]
    bpy.ops.object.mode_set(mode="OBJECT")
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
    _skin(context, arm, name, model)
    return arm


def _skin(context, arm, name, model):
    verts, faces, groups = [], [], []
    for b in model["bodies"]:
        start = len(verts)
        v = b["vertices"]
        verts += [tuple(v[k:k + 3]) for k in range(0, len(v), 3)]
        f = b["faces"]
        faces += [tuple(start + i for i in f[k:k + 3]) for k in range(0, len(f), 3)]
        groups.append((b["name"], range(start, len(verts))))
    mesh = bpy.data.meshes.new(name + " mesh")
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    for poly in mesh.polygons:
        poly.use_smooth = True
    mesh.materials.append(_material(name, COLORS[name]))
    obj = bpy.data.objects.new(name + " mesh", mesh)
    context.scene.collection.objects.link(obj)
    for body, indices in groups:
        obj.vertex_groups.new(name=body).add(list(indices), 1.0, "REPLACE")
    obj.parent = arm
    mod = obj.modifiers.new("dessin", "ARMATURE")
    mod.object = arm


def apply_figure(arm, figure):
    """Pose ``arm`` as the server's figure: per bone basis = rest^T L rest; the root's location too."""
    for pb in arm.pose.bones:
        q = figure["rotations"].get(pb.name)
        if q is None:
            continue
        rest = pb.bone.matrix_local.to_3x3()
        basis = rest.transposed() @ Quaternion(q).to_matrix() @ rest
        pb.rotation_quaternion = basis.to_quaternion()
        if pb.parent is None:
            pb.location = rest.transposed() @ (Vector(figure["root"]) - pb.bone.head_local)


def read_figure(arm):
    """The armature's pose, edited or not, as a figure: L = rest basis rest^T per bone."""
    rotations, root = {}, None
    for pb in arm.pose.bones:
        rest = pb.bone.matrix_local.to_3x3()
        basis = pb.matrix_basis
        local = rest @ basis.to_3x3() @ rest.transposed()
        rotations[pb.name] = list(local.to_quaternion().normalized())
        if pb.parent is None:
            root = list(pb.bone.head_local + rest @ basis.translation)
    return {"root": root, "rotations": rotations}


# --- what the buttons do ------------------------------------------------------------------

def _conn():
    if _link["conn"] is None:
        raise LinkError("not connected: press Connect (dessin serve must be running)")
    return _link["conn"]


def sync(context, force=False):
    """Take the served pose once; the armature moves only when the doll's pose changed."""
    reply = _conn().request("pose", **({} if force else {"since": _link["seq"]}))
    status = reply["error"] or ("doll moving" if reply["moving"] else "live")
    if context.scene.dessin.status != status:
        context.scene.dessin.status = status
    if "figure" in reply:
        arm = build_figure(context, ARMATURE, _link["model"])
        apply_figure(arm, reply["figure"])
        _link["seq"] = reply["seq"]
        return True
    return False


def tick():
    """The timer while connected (bpy.app.timers, every SYNC_PERIOD_S): sync when Follow the doll is on."""
    if _link["conn"] is None:
        return None
    try:
        if bpy.context.scene.dessin.follow:
            sync(bpy.context)
    except LinkError as e:
        disconnect()
        print(f"dessin: {e}")
        return None
    now = time.monotonic()
    _link["due"] = max(_link["due"] + SYNC_PERIOD_S, now)
    return min(SYNC_PERIOD_S, _link["due"] - now)


def connect(context, address, token=""):
    disconnect()
    conn = Connection(address, token)
    _link.update(conn=conn, model=conn.request("model"), seq=None, due=time.monotonic())
    context.scene.dessin.address = address
    sync(context, force=True)
    if not bpy.app.timers.is_registered(tick):
        bpy.app.timers.register(tick, first_interval=SYNC_PERIOD_S)


def disconnect():
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)
    if _link["conn"] is not None:
        _link["conn"].close()
    _link.update(conn=None, seq=None)


class _Op:
    bl_options = {"REGISTER"}

    def execute(self, context):
        try:
            message = self.run(context)
        except LinkError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        if message:
            self.report({"INFO"}, message)
        return {"FINISHED"}


class DESSIN_OT_connect(_Op, bpy.types.Operator):
    """Connect to dessin serve and follow the doll (60 times a second)"""
    bl_idname = "dessin.connect"
    bl_label = "Connect"
    address: bpy.props.StringProperty(name="Address", description="dessin serve's HOST:PORT", default="")
    token: bpy.props.StringProperty(name="Token", description="the token dessin serve printed (not loopback)", default="")

    def run(self, context):
        settings = context.scene.dessin
        connect(context, self.address or settings.address, self.token or settings.token)
        return f"connected to {settings.address}"


class DESSIN_OT_disconnect(_Op, bpy.types.Operator):
    """Stop following the doll"""
    bl_idname = "dessin.disconnect"
    bl_label = "Disconnect"

    def run(self, context):
        disconnect()
        context.scene.dessin.status = "not connected"


class DESSIN_OT_sync(_Op, bpy.types.Operator):
    """Take the doll's pose once"""
    bl_idname = "dessin.sync"
    bl_label = "Sync"

    def run(self, context):
        sync(context, force=True)


class DESSIN_OT_suggest(_Op, bpy.types.Operator):
    """Suggest a pose easier to hold: poses the armature 'dessin suggestion'"""
    bl_idname = "dessin.suggest"
    bl_label = "Suggest"

    def run(self, context):
        reply = _conn().request("suggest", timeout=SUGGEST_TIMEOUT_S)
        apply_figure(build_figure(context, SUGGESTION, _link["model"]), reply["figure"])
        return reply["summary"]


def _armature():
    """The live armature, which Connect makes."""
    arm = bpy.data.objects.get(ARMATURE)
    if arm is None:
        raise LinkError("no armature 'dessin' yet: press Connect")
    return arm


class DESSIN_OT_keyframe(_Op, bpy.types.Operator):
    """Record the armature's pose as a keyframe of its action, then step the frame"""
    bl_idname = "dessin.keyframe"
    bl_label = "Keyframe"

    def run(self, context):
        arm = _armature()
        scene = context.scene
        frame = scene.frame_current
        for pb in arm.pose.bones:
            pb.keyframe_insert("rotation_quaternion", frame=frame, group=pb.name)
            if pb.parent is None:
                pb.keyframe_insert("location", frame=frame, group=pb.name)
        scene.frame_set(frame + scene.dessin.frame_step)
        return f"keyframe at frame {frame}"


class DESSIN_OT_send(_Op, bpy.types.Operator):
    """Send the armature's pose (edited or not) to the doll, which moves there safely"""
    bl_idname = "dessin.send"
    bl_label = "Send to doll"

    def run(self, context):
        arm = _armature()
        _conn().request("send", figure=read_figure(arm))
        return "sent: the doll is moving"


class DessinSettings(bpy.types.PropertyGroup):
    address: bpy.props.StringProperty(name="Address", default="127.0.0.1:7007")
    token: bpy.props.StringProperty(name="Token", default="", subtype="PASSWORD")
    follow: bpy.props.BoolProperty(name="Follow the doll", default=True,
                                   description="move the armature whenever the doll's pose changes")
    frame_step: bpy.props.IntProperty(name="Frame step", default=10, min=0,
                                      description="frames to step after each Keyframe")
    status: bpy.props.StringProperty(name="Status", default="not connected")


class DESSIN_PT_panel(bpy.types.Panel):
    bl_label = "dessin"
    bl_idname = "DESSIN_PT_panel"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "dessin"

    def draw(self, context):
        s, col = context.scene.dessin, self.layout.column(align=True)
        col.prop(s, "address")
        col.prop(s, "token")
        row = col.row(align=True)
        row.operator("dessin.connect")
        row.operator("dessin.disconnect", text="", icon="X")
        col.label(text=s.status)
        col.prop(s, "follow")
        col.separator()
        col.operator("dessin.suggest")
        row = col.row(align=True)
        row.operator("dessin.keyframe")
        row.prop(s, "frame_step", text="")
        col.operator("dessin.send")


CLASSES = (DessinSettings, DESSIN_OT_connect, DESSIN_OT_disconnect, DESSIN_OT_sync, DESSIN_OT_suggest,
           DESSIN_OT_keyframe, DESSIN_OT_send, DESSIN_PT_panel)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.dessin = bpy.props.PointerProperty(type=DessinSettings)


def unregister():
    disconnect()
    del bpy.types.Scene.dessin
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
