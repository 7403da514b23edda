# A GitHub Actions workflow for your own repository (copy it to .github/workflows/): it takes a
# released FMU of this project and checks its outputs against the reference results the FMU
# ships (documentation/reference/ inside it), with the default band of `ehss validate`.
#
# Set in the repository's Actions variables:
#   FMU_URL        where the released FMU is downloaded from (e.g. a release asset)
#   EHSS_PACKAGE   what pip installs to get the `ehss` command (e.g. a git+https URL at a tag)
name: validate-fmu

on:
  push:
  workflow_dispatch:

jobs:
  validate:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        python: ["3.10", "3.11", "3.12"]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - name: Install ehss
        run: python -m pip install "${{ vars.EHSS_PACKAGE }}"
      - name: Fetch the released FMU
        run: curl --fail --location --output EhssPlant.fmu "${{ vars.FMU_URL }}"
      - name: Validate against its shipped reference results
        run: examples/ci/validate_fmu.sh EhssPlant.fmu validation
      - name: Keep the reports (JUnit, JSON, plots of failing variables)
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: validation-py${{ matrix.python }}
          path: validation/
