"""Control and coordination: mission runners, metrics and reports."""
