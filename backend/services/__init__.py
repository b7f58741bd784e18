"""Server-side services of the REST API: request/response models, run execution with a bounded
queue, sweeps in worker processes, trace exports.  No FastAPI routing here (see ``backend.api``)."""
