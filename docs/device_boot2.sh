#!/usr/bin/env bash
# The GPU machine ready in two calls instead of ../shared/device/README.md's three. Machines are often taken back after
# a call or two, so every boot call saved is a call that measures. warp-lang's wheel (149 MB, zip deflate) is repacked
# here with xz: its core library warp.so (285 MB) in one xz stream with a 256 MiB dictionary (~78 MB), the rest of the
# package without its examples and tests (~20 MB); that plus .device/whl (~14 MB) fits two calls of 64 MiB each with
# the tracked files. The device side unpacks with Python's lzma (the image may lack xz) and checks warp.so's sha256.
# Run once here, after ../shared/device/prepare.sh (it reads the three chunks that prepare.sh wrote). Then:
#   call 1  carry [".device/whl", ".device/b1"]   bash .device/b1/boot.sh
#   call 2  carry [".device/b2"]                  bash .device/b2/boot.sh && . /tmp/hexdesign-env.sh && <first GPU command>
set -euo pipefail
root=$(git rev-parse --show-toplevel); cd "$root"
W=warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cat .device/w1/part1 .device/w2/part2 .device/w3/part3 > "$tmp/$W"
echo "c797f5f4aa9925f676e20dd28e5416fee794499f3f3c0a5b66f2d4dfc2de9e32  $tmp/$W" | sha256sum -c --quiet
(cd "$tmp" && python3 -m zipfile -e "$W" x)
so_sha=$(sha256sum "$tmp/x/warp/bin/warp.so" | cut -d' ' -f1)
echo "compressing warp.so (a few minutes on 2 cores)"
xz --lzma2=preset=9e,dict=256MiB -T1 -c "$tmp/x/warp/bin/warp.so" > "$tmp/warp.so.xz"
tar -C "$tmp/x" -cf - --exclude=warp/bin/warp.so --exclude=warp/examples --exclude=warp/tests warp warp_lang-1.19.0.dist-info \
  | xz -9e -T1 > "$tmp/rest.tar.xz"
# call 1 carries .device/whl too: give it the smaller share of warp.so so that both calls keep the same room
tracked=$(git ls-files -z | xargs -0 du -cb | tail -1 | cut -f1)
whl=$(du -cb .device/whl/* | tail -1 | cut -f1)
total=$(( $(stat -c %s "$tmp/warp.so.xz") + $(stat -c %s "$tmp/rest.tar.xz") + whl ))
first=$(( total / 2 - whl - $(stat -c %s "$tmp/rest.tar.xz") ))
rm -rf .device/b1 .device/b2; mkdir -p .device/b1 .device/b2
head -c $first "$tmp/warp.so.xz" > .device/b1/so.1; tail -c +$((first + 1)) "$tmp/warp.so.xz" > .device/b2/so.2
mv "$tmp/rest.tar.xz" .device/b1/
cat > .device/b1/boot.sh <<'EOF'
#!/usr/bin/env bash
# Device side, call 1 of 2 (docs/device_boot2.sh): the small wheels, warp's Python package, the first share of warp.so.
set -e
rm -rf /tmp/wc /tmp/site_warp; mkdir -p /tmp/wc /tmp/site_warp && cp .device/b1/so.1 /tmp/wc/
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site .device/whl/*.whl
python3 -c "import tarfile; tarfile.open('.device/b1/rest.tar.xz').extractall('/tmp/site_warp', filter='data')"
echo "boot 1 of 2 done: call 2 now"
EOF
cat > .device/b2/boot.sh <<EOF
#!/usr/bin/env bash
# Device side, call 2 of 2 (docs/device_boot2.sh): the rest of warp.so, checked, and the environment file.
set -e
[ -f /tmp/wc/so.1 ] && [ -d /tmp/site_warp/warp ] || { echo "call 1's files are gone: the machine went cold; start again at call 1"; exit 3; }
cat /tmp/wc/so.1 .device/b2/so.2 | python3 -c "import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.stdin.buffer), open('/tmp/site_warp/warp/bin/warp.so', 'wb'), 1 << 24)"
echo "$so_sha  /tmp/site_warp/warp/bin/warp.so" | sha256sum -c --quiet
echo 'export PYTHONPATH=/tmp/site_warp:/tmp/site:\$PWD\${PYTHONPATH:+:\$PYTHONPATH} PYTHONUNBUFFERED=1' > /tmp/hexdesign-env.sh
. /tmp/hexdesign-env.sh && python3 -c "import warp as wp, torchrl, hydra; wp.init(); print('device ready: warp', wp.__version__, 'torchrl', torchrl.__version__)"
EOF
room=67108864
for c in "1 $((whl + $(du -cb .device/b1/* | tail -1 | cut -f1)))" "2 $(du -cb .device/b2/* | tail -1 | cut -f1)"; do
  set -- $c; echo "call $1 carries $(( $2 / 1048576 )) MiB + tracked $(( tracked / 1048576 )) MiB; room left $(( (room - $2 - tracked) / 1048576 )) MiB"
done
