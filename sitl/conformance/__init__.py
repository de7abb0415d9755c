"""The bundled vehicle against ArduCopter 4.7's SITL: its recordings' targets replayed
in-process, measured with the recordings' own metrics (docs/conformance.md)."""
