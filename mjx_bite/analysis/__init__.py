"""Tables and plots from saved results (numpy, pandas, matplotlib; no tracing)."""
