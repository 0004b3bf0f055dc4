"""Per-user memory: users, their models, sessions and interactions, in SQLite or on a PostgreSQL server."""
