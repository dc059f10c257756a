"""fcu: a quadrotor flight-controller emulator (the IFTSMC cascade of Trung & Nga, 2024)."""

__version__ = "0.1.0"
