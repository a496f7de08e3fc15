#!/usr/bin/env bash
# Start a throw-away PostgreSQL server (Debian package) for the storage tests and print the
# export line for SEASCOPE_TEST_POSTGRES_URL:   eval "$(.ci/postgres.sh)"
# Everything goes to stderr except the final `export …` line.
set -euo pipefail
PGUSER_NAME=${PGUSER_NAME:-seascope}
PGPASS=${PGPASS:-seascope}
PGDB=${PGDB:-seascope_test}
PGPORT=${PGPORT:-5433}
{
  if ! ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq postgresql >/dev/null
  fi
  PGBIN=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
  DATA=${PGDATA_DIR:-/tmp/seascope-pg}
  SUDO=()
  if [ "$(id -u)" = 0 ]; then SUDO=(runuser -u postgres --); fi
  if [ ! -f "$DATA/PG_VERSION" ]; then
    mkdir -p "$DATA"
    [ "$(id -u)" = 0 ] && chown postgres:postgres "$DATA"
    "${SUDO[@]}" "$PGBIN/initdb" -D "$DATA" -A trust -U postgres >/dev/null
  fi
  if ! "${SUDO[@]}" "$PGBIN/pg_ctl" -D "$DATA" status >/dev/null 2>&1; then
    "${SUDO[@]}" "$PGBIN/pg_ctl" -D "$DATA" -l "$DATA/server.log" -w \
      -o "-p $PGPORT -k /tmp -c listen_addresses=127.0.0.1 -c fsync=on" start >/dev/null
  fi
  PSQL=("${SUDO[@]}" "$PGBIN/psql" -h /tmp -p "$PGPORT" -U postgres -v ON_ERROR_STOP=1 -qAt)
  if [ "$("${PSQL[@]}" -c "SELECT 1 FROM pg_roles WHERE rolname='$PGUSER_NAME'")" != 1 ]; then
    "${PSQL[@]}" -c "CREATE ROLE $PGUSER_NAME LOGIN PASSWORD '$PGPASS'"
  fi
  if [ "$("${PSQL[@]}" -c "SELECT 1 FROM pg_database WHERE datname='$PGDB'")" != 1 ]; then
    "${PSQL[@]}" -c "CREATE DATABASE $PGDB OWNER $PGUSER_NAME"
  fi
} >&2
echo "export SEASCOPE_TEST_POSTGRES_URL=postgresql+psycopg://$PGUSER_NAME:$PGPASS@127.0.0.1:$PGPORT/$PGDB"
