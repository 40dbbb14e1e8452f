from armcli.cli.app import run

run()
