"""Seeing poses: the mannequin mesh, what a picture draws, cameras, the OpenGL
renderer (headless and in a window), and the live suggestion."""
