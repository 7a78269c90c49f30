"""Studies over many episodes: fitting the emulator to the 1989 hardware
(:mod:`gauche_pin.studies.hardware_1989`)."""
