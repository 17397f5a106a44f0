"""The online side: clocks, the flight profile and (next) the fixed-rate flight loop of `gcs fly`."""
