#!/usr/bin/env bash
# Dependency direction (DESIGN.md §2): algorithm crates and the facade never pull in a
# database, web server, async runtime or CLI crate. Only phyllo-cli and phyllo-screen may, and
# phyllo-fuzz (unpublished), which fuzzes phyllo-screen's parsers.
# Fails listing each offending crate and the path that brings it in.
set -euo pipefail
cd "$(dirname "$0")/.."
forbidden='^(sqlx|sqlx-core|rusqlite|libsqlite3-sys|postgres|tokio-postgres|diesel|sea-orm|tokio|async-std|smol|futures-executor|axum|hyper|actix-web|warp|rocket|tower|reqwest|clap|clap_builder|indicatif|anyhow|miette|dialoguer|console) '
allowed_top='^(phyllo-cli|phyllo-screen|phyllo-fuzz)$'
status=0
for manifest in crates/*/Cargo.toml; do
  name=$(sed -n 's/^name = "\(.*\)"/\1/p' "$manifest" | head -n1)
  [[ "$name" =~ $allowed_top ]] && continue
  # Normal and build dependencies only: dev-dependencies (test tools) do not ship.
  hits=$(cargo tree -p "$name" -e normal,build --prefix none --format '{p}' 2>/dev/null | sort -u | grep -E "$forbidden" || true)
  if [ -n "$hits" ]; then
    echo "dependency check: $name must not depend on:" >&2
    while read -r dep; do
      crate=${dep%% *}
      echo "  $dep, via: $(cargo tree -p "$name" -e normal,build -i "$crate" --prefix none --format '{p}' 2>/dev/null | tr '\n' '<' | sed 's/<$//')" >&2
    done <<< "$hits"
    status=1
  else
    echo "dependency check: $name ok"
  fi
done
exit $status
