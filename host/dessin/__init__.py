"""dessin: a drawing doll that suggests natural poses.

The data flows one way (see docs/DESIGN.md): servo ticks or a pose file become a
:class:`dessin.model.pose.Pose`; the body model, statics and objective score it; the
optimizer suggests a nearby pose; motion, rendering and exports consume it.
"""

__version__ = "0.1.0"
