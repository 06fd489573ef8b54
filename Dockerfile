# The README's two commands on a fresh debian:bookworm-slim container, which (like a
# debootstrap minbase root, see scripts/check_fresh_debian.sh) lacks libatomic1, libLLVM
# and python3-venv; scripts/setup.sh must install them itself.
#   docker build -t mimika-check . && docker run --rm mimika-check
FROM debian:bookworm-slim
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        python3 python3-venv git ca-certificates \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /root/mimika
COPY . .
CMD ["bash", "-c", "bash scripts/demo.sh && bash scripts/test.sh"]
