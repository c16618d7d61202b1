"""The shipped NAO case memory (built by ``python -m robot_agent.nao.experiment --memory-only --seed 1 --out robot_agent/nao/data``)."""
