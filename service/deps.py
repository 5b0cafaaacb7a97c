"""FastAPI dependencies: the store, the settings and the bearer-token check."""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .config import Settings
from .store import Store

_bearer = HTTPBearer(auto_error=False, description="the service's API token (--token)")


def get_store(request: Request) -> Store:
    """The service's :class:`Store`."""
    return request.app.state.store


def get_settings(request: Request) -> Settings:
    """The service's :class:`Settings`."""
    return request.app.state.settings


def require_token(request: Request,
                  credentials: Annotated[HTTPAuthorizationCredentials | None,
                                         Depends(_bearer)]) -> None:
    """Refuse the request with 401 unless it carries the configured bearer token."""
    token = request.app.state.settings.token
    if not token:
        return
    if credentials is None or not secrets.compare_digest(credentials.credentials.encode(),
                                                         token.encode()):
        raise HTTPException(status_code=401, detail="missing or invalid API token",
                            headers={"WWW-Authenticate": "Bearer"})


StoreDep = Annotated[Store, Depends(get_store)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
