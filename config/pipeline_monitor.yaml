# pipeline_monitor_node parameters.
publish_rate_hz: 1.0   # rate of monitor/status (Hz, > 0)
