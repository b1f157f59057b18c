#!/usr/bin/env bash
# The GPU machine ready in two calls instead of ../shared/device/README.md's three, MLflow's client included. Machines
# are often taken back after a call or two, so every boot call saved is a call that measures. warp-lang's wheel
# (149 MB, zip deflate) is repacked with xz: its core library warp.so (285 MB) as one stream with a 256 MiB dictionary
# (~62 MB: the per-architecture code in it repeats), the rest of the package without its examples and tests (~20 MB).
# The small wheels (.device/whl, from prepare.sh) and MLflow's (.device/mlflow, from docs/device_mlflow.sh) travel
# unpacked in two tar.xz (32 MB of wheels -> ~19 MB): unpacking a wheel into the target folder is what
# `pip install --no-deps --target` does, less the console scripts, which nothing on the device runs. Both calls then
# keep ~10 MiB of the 64 MiB for the tracked files' growth. The device unpacks with Python's lzma and tarfile (the
# image may lack xz) and checks warp.so's sha256. Run once here, after prepare.sh and docs/device_mlflow.sh:
#   call 1  carry [".device/b1"]   bash .device/b1/boot.sh && bash docs/gpu_session.sh mlflow-lite    (no warp needed)
#   call 2  carry [".device/b2"]   bash .device/b2/boot.sh && . /tmp/hexdesign-env.sh && <first GPU command>
set -euo pipefail
root=$(git rev-parse --show-toplevel); cd "$root"
W=warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cat .device/w1/part1 .device/w2/part2 .device/w3/part3 > "$tmp/$W"
echo "c797f5f4aa9925f676e20dd28e5416fee794499f3f3c0a5b66f2d4dfc2de9e32  $tmp/$W" | sha256sum -c --quiet
(cd "$tmp" && python3 -m zipfile -e "$W" x)
so_sha=$(sha256sum "$tmp/x/warp/bin/warp.so" | cut -d' ' -f1)
if [ ! -f .device/warp.so.xz ] || [ "$(cat .device/warp.so.sha256 2>/dev/null)" != "$so_sha" ]; then
  echo "compressing warp.so (a few minutes on 2 cores)"
  xz --lzma2=preset=9e,dict=256MiB -T1 -c "$tmp/x/warp/bin/warp.so" > .device/warp.so.xz.tmp
  mv .device/warp.so.xz.tmp .device/warp.so.xz; echo "$so_sha" > .device/warp.so.sha256
fi
tar -C "$tmp/x" -cf - --exclude=warp/bin/warp.so --exclude=warp/examples --exclude=warp/tests warp warp_lang-1.19.0.dist-info \
  | xz -9e -T2 > "$tmp/rest.tar.xz"
for d in whl mlflow; do
  mkdir -p "$tmp/u_$d"; for f in .device/$d/*.whl; do python3 -m zipfile -e "$f" "$tmp/u_$d"; done
  tar -C "$tmp/u_$d" -cf - . | xz -9e -T2 > "$tmp/$d.tar.xz"
done
size() { du -cb "$@" | tail -1 | cut -f1; }
small=$(size "$tmp/rest.tar.xz" "$tmp/whl.tar.xz" "$tmp/mlflow.tar.xz")
first=$(( (small + $(size .device/warp.so.xz)) / 2 - small ))   # call 1 takes the smaller share of warp.so
rm -rf .device/b1 .device/b2; mkdir -p .device/b1 .device/b2
head -c $first .device/warp.so.xz > .device/b1/so.1; tail -c +$((first + 1)) .device/warp.so.xz > .device/b2/so.2
mv "$tmp/rest.tar.xz" "$tmp/whl.tar.xz" "$tmp/mlflow.tar.xz" .device/b1/
cat > .device/b1/boot.sh <<'EOF'
#!/usr/bin/env bash
# Device side, call 1 of 2 (docs/device_boot2.sh): the small wheels and MLflow's into /tmp/site, warp's Python package
# into /tmp/site_warp, the first share of warp.so kept in /tmp/wc (the device's /tmp lasts while the machine is warm).
set -e
rm -rf /tmp/wc /tmp/site_warp; mkdir -p /tmp/wc /tmp/site /tmp/site_warp && cp .device/b1/so.1 /tmp/wc/
python3 -c "
import tarfile
for name, to in [('whl', '/tmp/site'), ('mlflow', '/tmp/site'), ('rest', '/tmp/site_warp')]:
    tarfile.open(f'.device/b1/{name}.tar.xz').extractall(to, filter='data')"
echo 'export PYTHONPATH=/tmp/site:$PWD${PYTHONPATH:+:$PYTHONPATH} PYTHONUNBUFFERED=1' > /tmp/hexdesign-env-lite.sh
echo "boot 1 of 2 done (no warp yet: . /tmp/hexdesign-env-lite.sh for what runs without it); call 2 now"
EOF
cat > .device/b2/boot.sh <<EOF
#!/usr/bin/env bash
# Device side, call 2 of 2 (docs/device_boot2.sh): the rest of warp.so, checked, and the environment file.
set -e
[ -f /tmp/wc/so.1 ] && [ -d /tmp/site_warp/warp ] || { echo "call 1's files are gone: the machine went cold; start again at call 1"; exit 3; }
cat /tmp/wc/so.1 .device/b2/so.2 | python3 -c "import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.stdin.buffer), open('/tmp/site_warp/warp/bin/warp.so', 'wb'), 1 << 24)"
echo "$so_sha  /tmp/site_warp/warp/bin/warp.so" | sha256sum -c --quiet
echo 'export PYTHONPATH=/tmp/site_warp:/tmp/site:\$PWD\${PYTHONPATH:+:\$PYTHONPATH} PYTHONUNBUFFERED=1' > /tmp/hexdesign-env.sh
. /tmp/hexdesign-env.sh && python3 -c "import warp as wp, torchrl, hydra, mlflow; wp.init(); print('device ready: warp', wp.__version__, 'torchrl', torchrl.__version__, 'mlflow', mlflow.__version__)"
EOF
room=67108864; tracked=$(git ls-files -z | xargs -0 du -cb | tail -1 | cut -f1)
for c in "1 $(size .device/b1/*)" "2 $(size .device/b2/*)"; do
  set -- $c; echo "call $1 carries $(( $2 / 1048576 )) MiB + tracked $(( tracked / 1048576 )) MiB; room left $(( (room - $2 - tracked) / 1048576 )) MiB"
done
