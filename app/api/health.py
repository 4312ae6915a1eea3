"""/api/health: liveness, the job queue and worker, the job kinds."""

from __future__ import annotations

from typing import Any

from app.api.deps import SessionDep, router
from app.api.schemas import Health
from app.jobs import kinds

api = router(prefix="/api", tags=["health"])


@api.get("/health", response_model=Health,
         summary="Liveness, queue, worker and the job kinds (name -> description)")
async def health(session: SessionDep) -> dict[str, Any]:
    # on the event loop: what it reads is in memory (a liveness probe that waits for a thread
    # measures the thread pool, not the server)
    return {"status": "ok", "workspace": str(session.storage.root), **session.jobs.status(),
            "kinds": {name: k.description for name, k in kinds.KINDS.items()}}
