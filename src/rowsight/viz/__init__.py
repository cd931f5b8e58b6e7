"""Drawing, overlays, HTML reports and live sinks. No algorithm imports this layer."""
