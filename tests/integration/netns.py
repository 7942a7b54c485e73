"""Emulated LAN hosts for the tests: one network namespace per host, each joined by a veth pair
to a bridge in a namespace of its own, with an address of its own (198.18.0.0/24, the range set
aside for testing network devices). Faults per host with nftables in that host's namespace:
drop a fraction of packets at random, or all of them for a while (a partition). Nothing leaves
the namespaces the fixture made, and all of them are removed afterwards, even when a test fails.
(tc netem is not in this kernel: no delay emulation here.)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid

PREFIX = "flt"  # every namespace this module makes starts with it (stale ones are removed)
SUBNET = "198.18.0"


def _run(*argv: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, check=check, timeout=30)


def unavailable() -> str | None:
    """Why namespace tests cannot run here (None if they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    for tool in ("ip", "nft"):
        if shutil.which(tool) is None:
            return f"'{tool}' is not installed (apt-get install {'iproute2' if tool == 'ip' else 'nftables'})"
    probe = f"{PREFIX}{os.getpid()}xprobe{uuid.uuid4().hex[:6]}"
    made = _run("ip", "netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"cannot create a network namespace: {made.stderr.strip()}"
    _run("ip", "netns", "del", probe, check=False)
    return None


def _owner_alive(name: str) -> bool:
    """Whether the process that made a namespace of ours (its pid follows PREFIX) still runs."""
    pid = name[len(PREFIX):].split("x", 1)[0]
    return pid.isdigit() and os.path.exists(f"/proc/{pid}")


def remove_stale() -> None:
    """Namespaces left by a test run that was killed before its cleanup (not those of a test
    that another pytest worker is running now)."""
    out = _run("ip", "netns", "list", check=False).stdout
    for line in out.splitlines():
        name = line.split()[0] if line.split() else ""
        if name.startswith(PREFIX) and not _owner_alive(name):
            _run("ip", "netns", "del", name, check=False)


class Lan:
    """Hosts by name on one emulated switch; addr(name) is the host's address."""

    def __init__(self, hosts: list[str]):
        self.tag = uuid.uuid4().hex[:5]
        owner = f"{PREFIX}{os.getpid()}x{self.tag}"  # whose they are: remove_stale leaves a live owner's
        self.bridge = f"{owner}br"
        self.hosts = {h: f"{owner}{h}" for h in hosts}
        self.addrs = {h: f"{SUBNET}.{k + 1}" for k, h in enumerate(hosts)}
        self.made: list[str] = []
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        _run("ip", "netns", "add", self.bridge)
        self.made.append(self.bridge)
        _run("ip", "-n", self.bridge, "link", "add", "br0", "type", "bridge")
        _run("ip", "-n", self.bridge, "link", "set", "br0", "up")
        for k, (host, ns) in enumerate(self.hosts.items()):
            _run("ip", "netns", "add", ns)
            self.made.append(ns)
            a, b = f"v{self.tag}{k}a", f"v{self.tag}{k}b"  # at most 15 characters
            _run("ip", "link", "add", a, "netns", ns, "type", "veth", "peer", "name", b, "netns", self.bridge)
            _run("ip", "-n", ns, "link", "set", a, "name", "eth0")
            _run("ip", "-n", ns, "addr", "add", f"{self.addrs[host]}/24", "dev", "eth0")
            _run("ip", "-n", ns, "link", "set", "eth0", "up")
            _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "-n", self.bridge, "link", "set", b, "master", "br0")
            _run("ip", "-n", self.bridge, "link", "set", b, "up")
            # the host's own fault table: an input and an output chain, empty until told
            self.nft(host, "add table inet fleet")
            for hook in ("input", "output"):
                self.nft(host, f"add chain inet fleet {hook} {{ type filter hook {hook} priority 0 ; }}")

    def addr(self, host: str) -> str:
        return self.addrs[host]

    def argv(self, host: str, argv: list[str]) -> list[str]:
        """argv run inside host's namespace."""
        return ["ip", "netns", "exec", self.hosts[host], *argv]

    def nft(self, host: str, rule: str) -> None:
        _run("ip", "netns", "exec", self.hosts[host], "nft", *rule.split())

    def clear_faults(self, host: str) -> None:
        for hook in ("input", "output"):
            self.nft(host, f"flush chain inet fleet {hook}")

    def loss(self, host: str, fraction: float) -> None:
        """Drop this fraction of the host's packets at random, both ways (loopback untouched)."""
        self.clear_faults(host)
        permille = int(round(fraction * 1000))
        for hook, dev in (("input", "iifname"), ("output", "oifname")):
            self.nft(host, f"add rule inet fleet {hook} {dev} eth0 numgen random mod 1000 < {permille} drop")

    def partition(self, host: str) -> None:
        """Drop every packet of the host on the LAN until heal()."""
        self.clear_faults(host)
        for hook, dev in (("input", "iifname"), ("output", "oifname")):
            self.nft(host, f"add rule inet fleet {hook} {dev} eth0 drop")

    def heal(self, host: str) -> None:
        self.clear_faults(host)

    def close(self) -> None:
        for ns in reversed(self.made):
            _run("ip", "netns", "del", ns, check=False)
        self.made.clear()
