"""Command-line stages: each turns a ConfigDict into typed values, runs one stage."""
