"""Studies over many closed-loop runs: tuning, comparison, preset-time sweep, reproduction."""
