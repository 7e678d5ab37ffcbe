# docker compose -f docker/compose.yaml up   (REPRISE_TOKEN must be set in the environment)
services:
  reprise:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8000:8000"
    environment:
      REPRISE_TOKEN: ${REPRISE_TOKEN:?set REPRISE_TOKEN: the service is reachable from other machines}
    volumes:
      - reprise-data:/data
volumes:
  reprise-data:
