"""Vision: camera model, calibration, reconstruction and block detection (no simulator, no hardware imports)."""
