"""The HREDM service: a FastAPI app (REST + a WebSocket per session) and the browser console it serves."""
