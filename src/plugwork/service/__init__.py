"""The application level over a running robot: the robot host (loop thread, one command door,
published state), the state machine of its modes, the typed API contract, the FastAPI app with
its stream, and the web app (static/)."""
