#!/usr/bin/env bash
# System packages the LAN tests use (emulated hosts: iproute2 for namespaces, nftables for
# loss and partitions). Installed when missing and we are root; otherwise those tests are
# skipped with the reason printed.
missing=()
command -v ip >/dev/null 2>&1 || missing+=(iproute2)
command -v nft >/dev/null 2>&1 || missing+=(nftables)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing ${missing[*]} (LAN tests)" >&2
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"; } >/dev/null 2>&1 \
      || echo "could not install ${missing[*]}: the LAN tests will be skipped" >&2
  else
    echo "${missing[*]} missing and not root: the LAN tests will be skipped" >&2
  fi
fi
