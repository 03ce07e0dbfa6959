"""Command-line stages: each converts a ConfigDict into typed values and runs one stage."""
