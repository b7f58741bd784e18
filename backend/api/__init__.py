"""FastAPI routers, one per resource; ``backend.main`` assembles them."""
