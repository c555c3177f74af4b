"""How a run is judged: its signals, the metrics of a window, running metrics and segments."""
