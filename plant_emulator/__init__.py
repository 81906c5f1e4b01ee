"""The vehicle: an independent, higher-fidelity 4WID SUV model for HIL tests.

It never imports ``daemon``. It reads the shared vehicle description (``config/vehicle.yaml``)
and its own settings (``config/plant.yaml``: integration, command timeout, sensor noise and the
deliberate plant/controller mismatch knobs), and runs manoeuvres described in
``config/manoeuvres/*.yaml``. :class:`plant_emulator.plant.Plant` is the entry point.
"""
