"""The HTTP API: one router per resource (FastAPI's "bigger applications" layout).

``app.main.create_app`` includes the routers; ``deps`` holds the shared dependencies and the
route class that turns the session layer's domain errors into HTTP errors (only routers do).
"""
