"""Other tools' formats: BVH (import and export), glTF binary, URDF."""
