"""HTTP preconditions on motion versions: strong ETags and RFC 9110 If-Match / If-None-Match."""

from __future__ import annotations

import hashlib

from app.errors import PreconditionFailed


def etag_of(raw: bytes) -> str:
    """Strong ETag of a motion file's bytes."""
    return etag_of_digest(hashlib.sha256(raw))


def etag_of_digest(digest) -> str:
    """``etag_of`` from the SHA-256 of the bytes (a ``hashlib`` object fed block by block)."""
    return '"' + digest.hexdigest()[:32] + '"'


def _tags(header: str) -> list[str]:
    return [t.strip() for t in header.split(",") if t.strip()]


def check_preconditions(current: str | None, *, if_match: str | None = None,
                        if_none_match: str | None = None, what: str = "motion") -> None:
    """RFC 9110 If-Match / If-None-Match against the current ETag (None: no such resource).

    Raises:
        PreconditionFailed: the write would overwrite a version the client has not seen.
    """
    if if_match is not None:
        tags = _tags(if_match)
        if current is None:
            raise PreconditionFailed(f"If-Match: {what} does not exist (nothing to match)")
        if "*" not in tags and current not in tags:  # strong comparison: W/ tags never match
            raise PreconditionFailed(f"If-Match: {what} has changed (its ETag is now {current}); "
                                     "reload it and apply the change again")
    if if_none_match is not None and current is not None:
        tags = _tags(if_none_match)
        if "*" in tags or current in tags:
            raise PreconditionFailed(f"If-None-Match: {what} already exists (ETag {current})")
