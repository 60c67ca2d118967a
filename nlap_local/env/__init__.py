"""The line between a benchmark and an agent: what a policy or a describer may see, and what only the benchmark knows."""
