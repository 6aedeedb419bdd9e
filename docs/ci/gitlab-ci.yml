# talkbench as a regression gate in GitLab CI (docs/ci.md): include it in
# .gitlab-ci.yml and set the variables to your data. The talkbench lines
# between the two "talkbench gate" markers are run, in this order, by
# tests/runners/ci_recipe_test.cpp on the synthetic corpus.
talkbench-gate:
  image: debian:12
  variables:
    TB_DATASET: vocaset:/data/vocaset              # LAYOUT:DIR of the dataset
    TB_SPLIT: vocaset-faceformer                   # a small split keeps the job short
    BASE_CHECKPOINT: baseline/model.safetensors    # the main branch's checkpoint
    NEW_CHECKPOINT: checkpoints/model.safetensors  # this commit's
    TB_GATE_RULES: docs/ci/gate.rules
  script:
    - scripts/setup.sh talkbench && export PATH="$PWD/build/runners:$PATH"
    # >>> talkbench gate
    - talkbench score --dataset "$TB_DATASET" --split "$TB_SPLIT" --pred "model:$BASE_CHECKPOINT=model" --out runs/base
    - talkbench score --dataset "$TB_DATASET" --split "$TB_SPLIT" --pred "model:$NEW_CHECKPOINT=model" --out runs/new
    - xvfb-run -a talkbench compare runs/base runs/new --rules "$TB_GATE_RULES" --render --out runs/gate
    # <<< talkbench gate
  after_script:
    # compare.md as a merge-request note (needs a project access token in TB_NOTE_TOKEN)
    - >
      test -n "$CI_MERGE_REQUEST_IID" && test -n "$TB_NOTE_TOKEN" &&
      (command -v curl > /dev/null || apt-get install -y -q curl > /dev/null) &&
      curl --silent --request POST --header "PRIVATE-TOKEN: $TB_NOTE_TOKEN"
      --data-urlencode "body@runs/gate/compare.md"
      "$CI_API_V4_URL/projects/$CI_PROJECT_ID/merge_requests/$CI_MERGE_REQUEST_IID/notes" || true
  artifacts:
    when: always
    paths:
      - runs/gate/
      - runs/new/report.html
      - runs/new/tables.md
      - runs/new/summary.json
    reports:
      junit: runs/gate/compare.junit.xml
