"""/api/health: liveness, the job queue and worker, the job kinds."""

from __future__ import annotations

from typing import Any

from app.api.deps import ServiceDep, router
from app.api.schemas import Health

api = router(prefix="/api", tags=["health"])


@api.get("/health", response_model=Health,
         summary="Liveness, queue, worker and the job kinds (name -> description)")
async def health(service: ServiceDep) -> dict[str, Any]:
    # on the event loop: what it reads is in memory (a liveness probe that waits for a thread
    # measures the thread pool, not the server)
    return service.health()
