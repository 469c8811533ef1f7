"""One module per Spot API service the emulator serves; each defines a Servicer over an EmulatedRobot."""
