"""Camera type ``rx200_l515``: the L515 with depth aligned to colour in mm (``config_rx200_l515.RX200L515Config``,
``rx200_l515.RX200L515``; ``rx200_l515.open_l515`` / ``L515Source`` for the recorder and the expert)."""
