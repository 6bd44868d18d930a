"""Reference computations that share no code path with dessin's kernels.

Tests check dessin's batched kinematics and statics against these: scipy's
Rotation for the ZXY convention, one body at a time.
"""

import numpy as np
from scipy.spatial.transform import Rotation

from dessin.model.body import default_model


def scalar_fk(root_p, root_r, joints, model=None):
    """World rotations (scipy Rotation objects) and origins of all bodies, one body at a time."""
    model = model or default_model()
    rot = [Rotation.from_euler("ZXY", root_r)]
    org = [np.asarray(root_p, float)]
    for i in range(1, model.n_bodies):
        p = model.parent[i]
        org.append(org[p] + rot[p].apply(model.offset[i]))
        rot.append(rot[p] * Rotation.from_euler("ZXY", joints[i - 1]))
    return rot, org
