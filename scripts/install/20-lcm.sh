# LCM peers for tests/tests/lcm_*.rs (sourced by scripts/test).
# Debian bookworm's liblcm 1.3.1: lcm-gen (C oracle), lcm-logger, lcm-logplayer, liblcm.so for
# the C programs the tests compile (gcc); PyPI lcm 1.5.3: Python lcm-gen and bindings, whose
# wheel needs the system glib. See /docs/lcm.md.
apt_need liblcm-bin liblcm-dev liblcm-java libglib2.0-0 gcc libc6-dev iproute2
venv_need .peers/lcm lcm==1.5.3

# liblcm (and serocs) send to 239.255.76.67 with TTL 0. A host whose routing table has no route
# for multicast (a bare network namespace, some CI containers) needs one; add it on loopback
# only, and only when missing.
if ! ip route get 239.255.76.67 >/dev/null 2>&1; then
    echo "scripts/test: no route for LCM multicast; adding 224.0.0.0/4 on lo"
    sudo_ip=""
    [ "$(id -u)" -ne 0 ] && sudo_ip="sudo"
    $sudo_ip ip link set lo multicast on
    $sudo_ip ip route add 224.0.0.0/4 dev lo
fi
