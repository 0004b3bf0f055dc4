"""hredm: a service robot that empathises (HREDM, IEEE Access 2024).

Perception → recognition → decision → execution: see a user's emotion, propose the behavior most likely to
comfort or encourage them, ask before acting, and learn each user's preferences.
"""

__version__ = "0.1.0"
