"""Parameter presets of autobalancer, one TOML file each (installed as package data)."""
