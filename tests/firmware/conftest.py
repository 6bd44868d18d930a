"""Firmware tests: the C core through ctypes (sim/dxlsim/button_board.py)."""
