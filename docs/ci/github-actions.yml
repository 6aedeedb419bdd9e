# talkbench as a regression gate in GitHub Actions (docs/ci.md): copy to
# .github/workflows/talkbench-gate.yml and set the env block to your data.
# The talkbench steps between the two "talkbench gate" markers are run, in
# this order, by tests/runners/ci_recipe_test.cpp on the synthetic corpus.
name: talkbench gate
on: [pull_request]
permissions:
  contents: read
  pull-requests: write  # the comment
jobs:
  gate:
    runs-on: ubuntu-latest
    container: debian:12
    env:
      TB_DATASET: vocaset:/data/vocaset              # LAYOUT:DIR of the dataset (a cache or a mounted volume)
      TB_SPLIT: vocaset-faceformer                   # a small split keeps the job short
      BASE_CHECKPOINT: baseline/model.safetensors    # the main branch's checkpoint
      NEW_CHECKPOINT: checkpoints/model.safetensors  # this commit's
      TB_GATE_RULES: docs/ci/gate.rules
    steps:
      - uses: actions/checkout@v4
      - name: install talkbench (the README's set-up; talkbench and its plugins)
        run: scripts/setup.sh talkbench && echo "$PWD/build/runners" >> "$GITHUB_PATH"
      - name: fetch the checkpoints (from your artifact store)
        run: ls -l "$BASE_CHECKPOINT" "$NEW_CHECKPOINT"
      # >>> talkbench gate
      - name: score the baseline's checkpoint
        run: talkbench score --dataset "$TB_DATASET" --split "$TB_SPLIT" --pred "model:$BASE_CHECKPOINT=model" --out runs/base
      - name: score this commit's checkpoint
        run: talkbench score --dataset "$TB_DATASET" --split "$TB_SPLIT" --pred "model:$NEW_CHECKPOINT=model" --out runs/new
      - name: compare with the gate, rendering the change heatmaps under xvfb
        run: xvfb-run -a talkbench compare runs/base runs/new --rules "$TB_GATE_RULES" --render --out runs/gate
      # <<< talkbench gate
      - name: upload the report and heatmaps
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: talkbench-gate
          path: |
            runs/gate
            runs/new/report.html
            runs/new/tables.md
            runs/new/summary.json
      - name: show compare.md as the job summary
        if: always()
        run: cat runs/gate/compare.md >> "$GITHUB_STEP_SUMMARY"
      - name: post compare.md on the pull request
        if: always() && github.event_name == 'pull_request'
        uses: actions/github-script@v7
        with:
          script: |
            const body = require('fs').readFileSync('runs/gate/compare.md', 'utf8');
            await github.rest.issues.createComment({
              owner: context.repo.owner, repo: context.repo.repo, issue_number: context.issue.number, body});
