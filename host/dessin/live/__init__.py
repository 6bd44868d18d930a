"""The live link served to other programs: ``dessin serve`` (docs/blender.md).

``protocol`` (the messages, pinned in docs/DESIGN.md), ``figure`` (the model
message: bones and the mannequin mesh), ``source`` (pose sources a server can
own), ``server`` (the TCP server and its operations), ``vmc`` (the Virtual
Motion Capture sender). On the floor of batch/: it may import model, formats,
optimize and doll, never view.
"""
