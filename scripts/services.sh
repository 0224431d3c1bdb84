#!/usr/bin/env bash
# Starts what the tests need when it is not running: the local PostgreSQL server (the
# screening platform's tests run against it; $PHYLLO_TEST_PG points them elsewhere).
set -euo pipefail
if [ -n "${PHYLLO_TEST_PG:-}" ]; then
  exit 0
fi
if pg_isready -q -h 127.0.0.1 -p 5432 2>/dev/null; then
  exit 0
fi
if command -v pg_ctlcluster >/dev/null && [ -d /etc/postgresql ]; then
  version=$(ls /etc/postgresql | sort -V | tail -n1)
  echo "starting PostgreSQL $version"
  pg_ctlcluster --skip-systemctl-redirect "$version" main start
  for _ in $(seq 1 30); do
    pg_isready -q -h 127.0.0.1 -p 5432 && exit 0
    sleep 1
  done
fi
echo "PostgreSQL is not reachable at 127.0.0.1:5432 and could not be started here;" >&2
echo "start it, or set PHYLLO_TEST_PG=postgres://USER@HOST:PORT to a server the tests may use" >&2
exit 1
