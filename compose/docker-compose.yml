# Per-robot containers: the same deployment as the network-namespace tests (tests/netns,
# tests/faults), one container per host on a private team network, explicit endpoints, no
# multicast. Documentation of the layout, not run in CI (no container engine there); the tests
# check that its services launch compose files that load and agree (tests/deploy).
#
#   cross credentials make --team blue --out ~/qcbr-credentials     # once, outside the repository
#   CROSS_CREDENTIALS=~/qcbr-credentials docker compose -f compose/docker-compose.yml up --build
#
# Every service runs the project's image, built from the Dockerfile at the top of the repository.
# The credentials folder is mounted read-only; its files are 0600, so they must belong to the
# image's user, uid 1000 (make them as that user, or chown them). The simulator host is the team hub.

x-stack: &stack
  image: cross-qcbr:latest
  build:
    context: ..
    dockerfile: Dockerfile
  working_dir: /app
  volumes:
    - ${CROSS_CREDENTIALS:?the credentials folder, made by cross credentials make}:/etc/qcbr/credentials:ro
  networks: [team]
  restart: "no"

services:
  sim:
    <<: *stack
    command: >
      cross launch compose/sim_host.toml
      --set 'zenoh.listen=["tcp/10.77.0.1:7447"]'
      --set zenoh.credentials=/etc/qcbr/credentials
      --set trials=10
    networks:
      team: { ipv4_address: 10.77.0.1 }

  blue-1:
    <<: *stack
    depends_on: [sim]
    command: >
      cross launch compose/robot.toml --set run.name=blue-1 --set robots.blue.robots=[1]
      --set 'zenoh.connect=["tcp/10.77.0.1:7447"]'
      --set zenoh.credentials=/etc/qcbr/credentials
    networks:
      team: { ipv4_address: 10.77.0.11 }

  blue-2:
    <<: *stack
    depends_on: [sim]
    command: >
      cross launch compose/robot.toml --set run.name=blue-2 --set robots.blue.robots=[2]
      --set 'zenoh.connect=["tcp/10.77.0.1:7447"]'
      --set zenoh.credentials=/etc/qcbr/credentials
    networks:
      team: { ipv4_address: 10.77.0.12 }

networks:
  team:
    driver: bridge
    ipam:
      config: [{ subnet: 10.77.0.0/24 }]
