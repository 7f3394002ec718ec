# Open Job Description job template: render frames of a .blend with warptrace, each frame in SampleChunks
# sample subsets (machines of a farm render them in parallel), then merge each frame's subsets.
#
#   openjd run tools/farm/warptrace_render.template.yaml --step Merge --run-dependencies \
#       -p BlendFile=$PWD/scene.blend -p OutputDir=$PWD/out -p Frames=1-2 -p Samples=256 -p SampleChunks=3 \
#       -p WarptraceRoot=$PWD
#
# It is meant to serve as an AWS Deadline Cloud job bundle's template.yaml too (not tried: that needs an
# account). The workers need Blender with warptrace installed (README.md, "Install into Blender"; the Render
# step enables the add-on if it is not), and for the merge a Python 3 with numpy and OpenEXR. README.md
# ("On a render farm") says more.
specificationVersion: 'jobtemplate-2023-09'
name: Warp Trace render
description: Frames of a .blend rendered by warptrace, each frame in sample subsets merged into one image.

parameterDefinitions:
- name: BlendFile
  type: PATH
  objectType: FILE
  dataFlow: IN
  description: The .blend to render.
- name: OutputDir
  type: PATH
  objectType: DIRECTORY
  dataFlow: OUT
  description: Where the chunks (frame_####_chunk_K.exr) and the merged frames (frame_####.exr) go.
- name: Frames
  type: STRING
  default: "1"
  description: Frames to render, as an Open Job Description range ("1-10", "1,5,9").
- name: Samples
  type: INT
  default: 128
  minValue: 1
  description: Samples per pixel of the whole frame (Render Properties > Sampling > Samples).
- name: SampleChunks
  type: INT
  default: 1
  minValue: 1
  description: >
    Sample subsets per frame, one task each. With more than one, adaptive sampling is turned off so that the
    merged frame is the image one machine would render.
- name: BlenderExecutable
  type: STRING
  default: blender
- name: BlenderPythonPath
  type: STRING
  default: ""
  description: >
    PYTHONPATH for Blender's Python where warp-lang and numpy are not bundled with the add-on (a
    distribution's Blender, whose Python is the system's); empty for an extension with its wheels.
- name: PythonExecutable
  type: STRING
  default: python3
  description: A Python 3 with numpy and OpenEXR, for the merge.
- name: WarptraceRoot
  type: PATH
  objectType: DIRECTORY
  dataFlow: IN
  description: A copy of the warptrace repository (its tools/merge_chunks.py).

steps:
- name: Render
  stepEnvironments:
  - name: BlenderPython
    variables:
      PYTHONPATH: "{{Param.BlenderPythonPath}}"
  parameterSpace:
    taskParameterDefinitions:
    - name: Frame
      type: INT
      range: "{{Param.Frames}}"
    - name: Chunk
      type: INT
      range: "1-{{Param.SampleChunks}}"
  script:
    embeddedFiles:
    - name: Setup
      type: TEXT
      filename: warptrace_chunk.py
      data: |
        # Run by Blender before it renders: warptrace on, this task's sample subset, a float EXR out.
        import sys

        import addon_utils
        import bpy

        args = sys.argv[sys.argv.index("--") + 1:]
        chunk, chunks, samples = (int(a) for a in args)
        if "WARPTRACE" not in {e.bl_idname for e in bpy.types.RenderEngine.__subclasses__()}:
            names = [m.__name__ for m in addon_utils.modules() if m.__name__.split(".")[-1] == "warptrace"]
            for name in names[:1]:
                addon_utils.enable(name, default_set=True)
        scene = bpy.context.scene
        scene.render.engine = "WARPTRACE"
        settings = scene.warptrace
        settings.samples = samples
        size = -(-samples // chunks)  # ceil: the last subset may be shorter
        if (chunk - 1) * size >= samples:  # more chunks than samples: this one has none to render
            print(f"warptrace_chunk: subset {chunk}/{chunks} is empty ({samples} samples)")
            sys.exit(0)
        settings.use_sample_subset = chunks > 1
        settings.sample_offset = (chunk - 1) * size
        settings.sample_subset_length = size
        if chunks > 1 and settings.use_adaptive_sampling:
            print("warptrace_chunk: adaptive sampling off, so that the merged frame is one machine's image")
            settings.use_adaptive_sampling = False
        image = scene.render.image_settings
        if getattr(image, "media_type", "IMAGE") != "IMAGE":
            image.media_type = "IMAGE"  # a file saved for video output (Blender 5.x)
        image.file_format = "OPEN_EXR"
        image.color_depth = "32"
        image.color_mode = "RGBA"
        print(f"warptrace_chunk: subset {chunk}/{chunks}: samples {settings.sample_offset} to "
              f"{min(settings.sample_offset + size, samples) - 1} of {samples}")
    actions:
      onRun:
        command: "{{Param.BlenderExecutable}}"
        args:
        - "-b"
        - "{{Param.BlendFile}}"
        - "--python"
        - "{{Task.File.Setup}}"
        - "-o"
        - "{{Param.OutputDir}}/frame_####_chunk_{{Task.Param.Chunk}}"
        - "-F"
        - "OPEN_EXR"
        - "-x"
        - "1"
        - "-f"
        - "{{Task.Param.Frame}}"
        - "--"
        - "{{Task.Param.Chunk}}"
        - "{{Param.SampleChunks}}"
        - "{{Param.Samples}}"

- name: Merge
  dependencies:
  - dependsOn: Render
  parameterSpace:
    taskParameterDefinitions:
    - name: Frame
      type: INT
      range: "{{Param.Frames}}"
  script:
    actions:
      onRun:
        command: "{{Param.PythonExecutable}}"
        args:
        - "{{Param.WarptraceRoot}}/tools/merge_chunks.py"
        - "{{Param.OutputDir}}/frame_####.exr"
        - "{{Param.OutputDir}}/frame_####_chunk_*.exr"
        - "--frame"
        - "{{Task.Param.Frame}}"
