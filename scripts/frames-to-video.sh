#!/usr/bin/env bash
# The contact sheet (12 frames spread over the path) and the video (ffmpeg, 12 frames a second) of a fly-through's
# rendered frames, written beside them: OUTDIR/frames/frame_NNNN.png -> OUTDIR/contact-sheet.png, OUTDIR/flythrough.mp4,
# and where verender wrote slices beside them (--mpr OUTDIR/mpr/mpr_NNNN.png), OUTDIR/flythrough-mpr.mp4.
# Shared by flythrough.sh and the merge step of flythrough.sbatch.
#
#   scripts/frames-to-video.sh OUTDIR
set -euo pipefail
out=${1:?output folder holding frames/frame_NNNN.png}
step() { printf '== %s\n' "$*" >&2; }

step "contact sheet"
mapfile -t all < <(ls "$out"/frames/frame_*.png)
pick=()
n=${#all[@]}
(( n > 0 )) || { echo "frames-to-video.sh: no frames in $out/frames" >&2; exit 1; }
count=$(( n < 12 ? n : 12 ))
for ((i = 0; i < count; ++i)); do pick+=("${all[$(( i * n / count ))]}"); done
montage "${pick[@]}" -tile 6x -geometry 192x192+2+2 -background '#202020' "$out/.contact-sheet.tmp.png"
mv "$out/.contact-sheet.tmp.png" "$out/contact-sheet.png"

if command -v ffmpeg >/dev/null 2>&1; then
  step "video"
  # The frames' own numbers: a path rendered from frame A on (--frames A-B) starts at A.
  first=$(basename "${all[0]}" .png)
  ffmpeg -loglevel error -y -framerate 12 -start_number "$((10#${first#frame_}))" -i "$out/frames/frame_%04d.png" \
    -pix_fmt yuv420p "$out/.flythrough.tmp.mp4"
  mv "$out/.flythrough.tmp.mp4" "$out/flythrough.mp4"
  if compgen -G "$out/mpr/mpr_*.png" >/dev/null; then
    # The grid layout's size may be odd; yuv420p needs even sides.
    ffmpeg -loglevel error -y -framerate 12 -start_number "$((10#${first#frame_}))" -i "$out/mpr/mpr_%04d.png" \
      -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' -pix_fmt yuv420p "$out/.flythrough-mpr.tmp.mp4"
    mv "$out/.flythrough-mpr.tmp.mp4" "$out/flythrough-mpr.mp4"
  fi
else
  echo "frames-to-video.sh: ffmpeg is not installed (make deps installs it): no video" >&2
fi
