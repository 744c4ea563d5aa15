"""TOML scenarios: schema, building the experiment, simulation, results, figures, demo."""
