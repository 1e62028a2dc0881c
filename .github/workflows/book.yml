# Build the book at the `book` scale and publish it on GitHub Pages, as Jupyter Book's
# documentation describes ("Publish your book online", GitHub Pages). Turn it on in the repository's
# Settings > Pages > Source: "GitHub Actions". The same steps run locally:
#   python -m pip install -r requirements.txt && ERL_LITE_SCALE=book jupyter-book build .
name: book

on:
  push:
    branches: [main]
  workflow_dispatch:

permissions:
  contents: read
  pages: write
  id-token: write

concurrency:
  group: pages
  cancel-in-progress: false

jobs:
  build:
    runs-on: ubuntu-24.04
    timeout-minutes: 90
    env:
      ERL_LITE_SCALE: book
      MUJOCO_GL: egl
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: System packages (off-screen MuJoCo rendering; Graphviz draws the diagrams)
        run: sudo apt-get update -qq && sudo apt-get install -y -qq libegl1 graphviz >/dev/null
      - name: Python packages
        run: python -m pip install -r requirements.txt
      - name: Build the book (every chapter executes at the book scale)
        run: jupyter-book build . --keep-going
      - uses: actions/upload-pages-artifact@v3
        with:
          path: _build/html

  deploy:
    needs: build
    runs-on: ubuntu-24.04
    environment:
      name: github-pages
      url: ${{ steps.deployment.outputs.page_url }}
    steps:
      - id: deployment
        uses: actions/deploy-pages@v4
