# Renders an animation as a Kubernetes Indexed Job: pod K of N renders the frames f with
# f % N == K. Kubernetes sets JOB_COMPLETION_INDEX (K) but not the completion count, so
# DYNRAY_SHARDS must equal `completions` (dynray refuses to start without it). All pods write
# to one shared volume; temporary names carry host, PID and a random suffix, so pods never
# share a temporary file, and reruns skip only frames that are complete.
apiVersion: batch/v1
kind: Job
metadata:
  name: dynray-render
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: dynray
          image: dynray:latest   # an image with the dynray binary on PATH
          args: ["render", "/scenes/scene.glb", "--out", "/frames/frame_####.exr"]
          env:
            - name: DYNRAY_SHARDS
              value: "8"         # = completions
          resources:
            requests: { cpu: "4", memory: 4Gi }
          volumeMounts:
            - { name: scenes, mountPath: /scenes, readOnly: true }
            - { name: frames, mountPath: /frames }
      volumes:
        - name: scenes
          persistentVolumeClaim: { claimName: dynray-scenes }
        - name: frames
          persistentVolumeClaim: { claimName: dynray-frames }
