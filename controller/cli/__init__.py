"""Command-line interface: `viper` (main.py) and one module per sub-command."""
