"""The shipped NAO case memory (built by ``python -m team_runtime.apps.experiments.nao_adaptation --memory-only --seed 1 --out robot_agent/nao/data``)."""
