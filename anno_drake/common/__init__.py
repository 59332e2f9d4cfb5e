"""What every layer may use: reading typed YAML files (scenarios, configs) safely."""
