"""A session-wide throwaway PostgreSQL server for the study tests (Debian's `postgresql`, 127.0.0.1)."""

import pytest

from hexdesign.bench.postgres import ThrowawayPostgres, postgres_bin


@pytest.fixture(scope="session")
def postgres_url():
    pytest.importorskip("psycopg", reason="the PostgreSQL driver: pip install -e '.[postgres]'")
    if postgres_bin() is None:
        pytest.skip("PostgreSQL is not installed: apt-get install -y postgresql")
    with ThrowawayPostgres() as pg:
        yield pg.url


@pytest.fixture
def fresh_database(postgres_url):
    """An empty database of its own on the session's server, for one test."""
    import uuid

    import sqlalchemy as sa

    name = "t" + uuid.uuid4().hex[:12]
    engine = sa.create_engine(postgres_url, isolation_level="AUTOCOMMIT")
    with engine.connect() as c:
        c.execute(sa.text(f"CREATE DATABASE {name}"))
    engine.dispose()
    yield postgres_url.rsplit("/", 1)[0] + "/" + name
