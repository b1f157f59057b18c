"""Is a study's storage usable before the study is opened? An SQLite file that is not a database (or is
truncated) or a server that does not answer is one line naming the storage, and nothing is written to it
(optuna would otherwise create tables in it, or fail deep inside with a traceback)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from hexdesign.errors import ConfigError
from hexdesign.files import check_creatable
from hexdesign.tracking.config import MLFLOW_SCHEMES

CONNECT_TIMEOUT_S = 5  # a database server that has not answered by then is taken as down
SQLITE_HEADER = b"SQLite format 3\x00"


def _url(url: str, field: str):
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    try:
        u = make_url(url)
        u.get_dialect()
    except (ArgumentError, NoSuchModuleError, ValueError, TypeError):
        raise ConfigError(field, f"{url!r} is not a database URL SQLAlchemy knows (e.g. sqlite:///outputs/optuna.db, "
                                 "postgresql://user@host/db)") from None
    return u


def check_storage_url(url: str, field: str = "optimizer.storage") -> None:
    """The URL's form only (no I/O): a scheme SQLAlchemy has a dialect for."""
    _url(url, field)


def check_storage(url: str, field: str = "optimizer.storage", timeout_s: float = CONNECT_TIMEOUT_S, database_only: bool = False,
                  must_exist: bool = False) -> None:
    """Refuse a storage that cannot serve a study; a missing SQLite file is fine (optuna creates it) unless
    must_exist (a storage only read: a comparison's study, a migration's source, an MLflow run looked up), and its
    folder must be one that can be made. database_only: an MLflow tracking URI, which may also be a folder or an
    http(s) server (a server must answer its /health page)."""
    scheme = url.split("://", 1)[0].split("+")[0] if "://" in url else ""
    if database_only and scheme in ("http", "https"):
        _check_mlflow_server(url, field, timeout_s)
        return
    if database_only and (not scheme or scheme in MLFLOW_SCHEMES):
        return
    u = _url(url, field)
    if u.get_backend_name() == "sqlite":
        _check_sqlite(u.database, field, must_exist)
    else:
        _check_server(u, field, timeout_s)


def _check_mlflow_server(url: str, field: str, timeout_s: float) -> None:
    """An MLflow tracking server that does not answer is refused now (MLflow's client would retry for minutes, and
    only after the training)."""
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(url.rstrip("/") + "/health", timeout=timeout_s) as r:  # noqa: S310 - the user's own server
            if r.status >= 500:
                raise ConfigError(field, f"the MLflow server at {url} answers {r.status} on /health")
    except urllib.error.HTTPError as e:
        if e.code >= 500:
            raise ConfigError(field, f"the MLflow server at {url} answers {e.code} on /health") from None
    except (urllib.error.URLError, OSError, ValueError) as e:
        reason = getattr(e, "reason", e)
        raise ConfigError(field, f"the MLflow server at {url} does not answer ({reason})") from None


def _check_sqlite(database: str | None, field: str, must_exist: bool = False) -> None:
    if not database or database == ":memory:" or database.startswith("file:"):
        return
    path = Path(database)
    if path.is_dir():
        raise ConfigError(field, f"{path} is a directory, not an SQLite database file")
    if must_exist and not path.exists():
        raise ConfigError(field, f"{path} does not exist (nothing is read from a storage that is not there, nor created)")
    if not path.exists():
        check_creatable(path.parent, field)
        return
    if path.stat().st_size == 0:  # SQLite takes an empty file for an empty database
        if must_exist:  # only read: opening it would fill it with optuna's or MLflow's tables (100 kB to 1 MB)
            raise ConfigError(field, f"{path} is an empty file, not a storage with anything to read (left as it is)")
        return
    with open(path, "rb") as f:
        if f.read(len(SQLITE_HEADER)) != SQLITE_HEADER:
            raise ConfigError(field, f"{path} is not an SQLite database (its first bytes are not the SQLite header)")
    try:
        # mode=rw: never creates; the check only reads (a hot journal of a killed writer is rolled back, as any opener would)
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=rw", uri=True, timeout=120)
        try:
            rows = con.execute("PRAGMA quick_check").fetchall()
        finally:
            con.close()
    except sqlite3.DatabaseError as e:
        raise ConfigError(field, f"{path} is a damaged SQLite database ({e})") from None
    if rows != [("ok",)]:
        raise ConfigError(field, f"{path} is a damaged SQLite database (quick_check: {rows[0][0]})")


def _check_server(u, field: str, timeout_s: float) -> None:
    import sqlalchemy
    from sqlalchemy.pool import NullPool

    shown = u.render_as_string(hide_password=True)
    try:
        engine = sqlalchemy.create_engine(u, poolclass=NullPool, connect_args={"connect_timeout": max(1, int(timeout_s))})
    except ImportError as e:
        raise ConfigError(field, f"no driver for {u.drivername} is installed ({e}; for PostgreSQL: pip install 'hexdesign[postgres]')") from None
    try:
        with engine.connect() as con:
            con.execute(sqlalchemy.text("SELECT 1"))
    except sqlalchemy.exc.DBAPIError as e:
        reason = str(getattr(e, "orig", e)).strip().splitlines()
        raise ConfigError(field, f"{shown} does not answer ({reason[0] if reason else type(e).__name__})") from None
    finally:
        engine.dispose()
